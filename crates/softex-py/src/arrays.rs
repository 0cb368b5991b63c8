//! numpy arrays in and out: points of any real dtype and memory layout read as `float64`
//! triples, and results handed over as fresh C-contiguous arrays without a copy.

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{Element, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyModule;

use crate::error::value_error;

static NUMPY: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

/// The `numpy` module.
pub fn numpy(py: Python<'_>) -> PyResult<&Bound<'_, PyModule>> {
    NUMPY.get_or_try_init(py, || Ok::<_, PyErr>(py.import("numpy")?.unbind())).map(|m| m.bind(py))
}

/// Points read from an array-like of shape `(..., 3)`, as one C-contiguous `float64` buffer.
pub struct Points<'py> {
    array: PyReadonlyArrayDyn<'py, f64>,
    /// The shape without its last axis: the shape of one value per point.
    pub shape: Vec<usize>,
}

impl<'py> Points<'py> {
    /// Read `points` (anything `numpy.asarray` takes, of a real dtype: floats, or integers)
    /// as `(..., 3)`; `what` names the argument in errors.
    pub fn read(py: Python<'py>, points: &Bound<'py, PyAny>, what: &str) -> PyResult<Points<'py>> {
        let np = numpy(py)?;
        let a = np.call_method1("asarray", (points,))?;
        let kind: String = a.getattr("dtype")?.getattr("kind")?.extract()?;
        if !matches!(kind.as_str(), "f" | "i" | "u") {
            let dtype = a.getattr("dtype")?.str()?.to_string();
            return Err(value_error(format!(
                "{what} must be real numbers (a float or integer dtype), got dtype {dtype}"
            )));
        }
        let shape: Vec<usize> = a.getattr("shape")?.extract()?;
        if shape.last() != Some(&3) {
            return Err(value_error(format!(
                "{what} must have shape (N, 3) (or (..., 3): x, y, z last), got shape {}",
                shape_text(&shape)
            )));
        }
        let c = np.call_method1("ascontiguousarray", (a, np.getattr("float64")?))?;
        let array = c.cast_into::<PyArrayDyn<f64>>()?.readonly();
        Ok(Points { array, shape: shape[..shape.len() - 1].to_vec() })
    }

    /// The coordinates, `x y z` of each point in turn.
    pub fn coords(&self) -> &[f64] {
        self.array.as_slice().expect("made C-contiguous by numpy.ascontiguousarray")
    }

    /// How many points.
    pub fn len(&self) -> usize {
        self.array.len() / 3
    }
}

/// `(5, 2)` as Python writes a shape.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// `data` as a new numpy array of `shape` (its length must be the shape's product), without
/// copying.
pub fn to_array<'py, T: Element>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<T>,
) -> Bound<'py, PyArrayDyn<T>> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), data).expect("the data fills the shape");
    PyArrayDyn::from_owned_array(py, a)
}

/// `rows` of `N` values as a new `(len, N)` numpy array, without copying.
pub fn rows_to_array<'py, T: Element + Copy, const N: usize>(
    py: Python<'py>,
    rows: Vec<[T; N]>,
) -> Bound<'py, PyArrayDyn<T>> {
    let n = rows.len();
    to_array(py, &[n, N], rows.into_flattened())
}

/// A copy of `rows` as a new `(len, N)` numpy array.
pub fn copy_rows<'py, T: Element + Copy, const N: usize>(
    py: Python<'py>,
    rows: &[[T; N]],
) -> Bound<'py, PyArrayDyn<T>> {
    rows_to_array(py, rows.to_vec())
}
