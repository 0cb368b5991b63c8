//! Mesh exports (PLY, OBJ, glTF binary) written to any `std::io::Write`; the caller owns files.
