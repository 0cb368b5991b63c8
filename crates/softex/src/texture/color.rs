//! Colours: linear RGB in `f64`, read from `"#rrggbb"` (sRGB, decoded to linear) or `[r, g, b]`
//! (linear, each in 0..=1), and the scalar ↔ colour conversions every node uses.

use std::borrow::Cow;
use std::fmt;

use glam::DVec3;
use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

/// A linear RGB colour (not gamma-encoded), each channel normally in 0..=1.
///
/// In scene files a colour is either `"#rrggbb"` — sRGB as in CSS, decoded to linear with the
/// sRGB transfer function ([`srgb_to_linear`]) — or `[r, g, b]`, three *linear* numbers in 0..=1.
/// Colours are always written back as `[r, g, b]` (linear), so a round trip is lossless.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Color(pub [f64; 3]);

impl Color {
    /// Black, `[0, 0, 0]`.
    pub const BLACK: Color = Color([0.0; 3]);
    /// White, `[1, 1, 1]`.
    pub const WHITE: Color = Color([1.0; 3]);

    /// A colour from linear channels.
    #[must_use]
    pub const fn linear(r: f64, g: f64, b: f64) -> Color {
        Color([r, g, b])
    }

    /// A grey of linear value `v`.
    #[must_use]
    pub const fn grey(v: f64) -> Color {
        Color([v, v, v])
    }

    /// Parse `"#rrggbb"` (sRGB, hex digits in either case) into linear RGB.
    #[must_use]
    pub fn from_hex(s: &str) -> Option<Color> {
        let hex = s.strip_prefix('#')?;
        if hex.len() != 6 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        let channel = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).ok().map(srgb8_to_linear);
        Some(Color([channel(0)?, channel(2)?, channel(4)?]))
    }

    /// The colour as a `DVec3` (x = red).
    #[must_use]
    pub fn to_dvec3(self) -> DVec3 {
        DVec3::from_array(self.0)
    }

    /// The colour of a `DVec3` (x = red).
    #[must_use]
    pub fn from_dvec3(v: DVec3) -> Color {
        Color(v.to_array())
    }

    /// Relative luminance of the linear colour (Rec. 709 / sRGB primaries):
    /// `0.2126 r + 0.7152 g + 0.0722 b`.
    #[must_use]
    pub fn luminance(self) -> f64 {
        luminance(self.to_dvec3())
    }
}

/// Relative luminance of a linear RGB colour: `0.2126 r + 0.7152 g + 0.0722 b` (Rec. 709). This is
/// the scalar value of every colour node.
#[must_use]
pub fn luminance(c: DVec3) -> f64 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// The colour of a scalar: grey `clamp(s, 0, 1)` in every channel. This is the colour of every
/// scalar node (`noise` is in -1..1, so its negative half is black: feed it through a `ramp` to
/// see all of it).
#[must_use]
pub fn grey(s: f64) -> DVec3 {
    DVec3::splat(s.clamp(0.0, 1.0))
}

/// The sRGB decoding function (IEC 61966-2-1): `c / 12.92` for `c <= 0.04045`, else
/// `((c + 0.055) / 1.055)^2.4`; `c` and the result in 0..=1.
#[must_use]
pub fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The sRGB encoding function, inverse of [`srgb_to_linear`] (input clamped to 0..=1).
#[must_use]
pub fn linear_to_srgb(c: f64) -> f64 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// An 8-bit sRGB channel (`0..=255`) decoded to linear: [`srgb_to_linear`]`(v / 255)`, read from
/// a table of correctly rounded values (so `"#rrggbb"` decodes to the same bits on every
/// platform and in every build, which `powf` does not guarantee).
#[must_use]
pub fn srgb8_to_linear(v: u8) -> f64 {
    SRGB8_TO_LINEAR[usize::from(v)]
}

/// `srgb_to_linear(v / 255)` for `v` in `0..=255`, correctly rounded (computed with 60-digit
/// decimal arithmetic).
#[rustfmt::skip]
const SRGB8_TO_LINEAR: [f64; 256] = [
    0.0, 0.0003035269835488375, 0.000607053967097675, 0.0009105809506465125, 0.00121410793419535,
    0.0015176349177441874, 0.001821161901293025, 0.0021246888848418626, 0.0024282158683907,
    0.0027317428519395373, 0.003035269835488375, 0.0033465357638991586, 0.003676507324047435,
    0.004024717018496304, 0.0043914420374102925, 0.0047769534806937275, 0.005181516702338385,
    0.005605391624202721, 0.006048833022857052, 0.006512090792594472, 0.006995410187265385,
    0.00749903204322617, 0.008023192985384993, 0.008568125618069302, 0.009134058702220785,
    0.009721217320237844, 0.010329823029626936, 0.01096009400648824, 0.011612245179743881,
    0.012286488356915867, 0.012983032342173007, 0.013702083047289683, 0.014443843596092541,
    0.015208514422912706, 0.015996293365509628, 0.016807375752887377, 0.017641954488384078,
    0.01850022012837969, 0.019382360956935723, 0.02028856305665239, 0.021219010376003555,
    0.022173884793387375, 0.023153366178110403, 0.02415763244850475, 0.025186859627361623,
    0.02624122189484989, 0.02732089163907489, 0.028426039504420787, 0.029556834437808797,
    0.03071344373299362, 0.03189603307301152, 0.03310476657088505, 0.03433980680868216,
    0.03560131487502032, 0.03688945040110002, 0.03820437159534648, 0.03954623527673283,
    0.04091519690685317, 0.042311410620809654, 0.04373502925697345, 0.04518620438567554,
    0.04666508633688008, 0.048171824226889405, 0.04970656598412722, 0.051269458374043224,
    0.05286064702318025, 0.054480276442442355, 0.05612849004960008, 0.05780543019106721,
    0.059511238162981185, 0.061246054231617594, 0.06301001765316766, 0.06480326669290576,
    0.06662593864377288, 0.06847816984440015, 0.07036009569659588, 0.07227185068231748,
    0.07421356838014961, 0.07618538148130781, 0.07818742180518633, 0.08021982031446831,
    0.0822827071298148, 0.08437621154414877, 0.08650046203654974, 0.08865558628577294,
    0.09084171118340768, 0.09305896284668742, 0.09530746663096466, 0.09758734714186242,
    0.09989872824711389, 0.10224173308810128, 0.10461648409110416, 0.10702310297826759,
    0.10946171077829933, 0.11193242783690557, 0.11443537382697372, 0.11697066775851081,
    0.1195384279883456, 0.12213877222960184, 0.12477181756095046, 0.12743768043564743,
    0.13013647669036427, 0.13286832155381792, 0.13563332965520564, 0.13843161503245183,
    0.14126329114027164, 0.14412847085805772, 0.14702726649759498, 0.14995978981060853,
    0.15292615199615014, 0.15592646370782734, 0.15896083506088035, 0.162029375639111,
    0.1651321945016676, 0.1682694001896907, 0.17144110073282254, 0.17464740365558498,
    0.17788841598362912, 0.18116424424986013, 0.1844749945004409, 0.18782077230067779,
    0.19120168274079136, 0.1946178304415757, 0.1980693195599488, 0.20155625379439707,
    0.2050787363903169, 0.20863687014525567, 0.2122307574140551, 0.21586050011389915,
    0.21952619972926918, 0.22322795731680842, 0.22696587351009834, 0.23074004852434896,
    0.23455058216100508, 0.23839757381227095, 0.24228112246555472, 0.2462013267078354,
    0.2501582847299533, 0.2541520943308267, 0.25818285292159576, 0.262250657529696, 0.2663556048028623,
    0.27049779101306576, 0.27467731206038454, 0.27889426347681034, 0.28314874042999194,
    0.2874408377269174, 0.29177064981753587, 0.29613827079832095, 0.3005437944157764,
    0.3049873140698861, 0.30946892281750843, 0.3139887133757175, 0.31854677812509175,
    0.3231432091129507, 0.32777809805654207, 0.3324515363461792, 0.33716361504833026,
    0.34191442490866075, 0.3467040563550295, 0.3515325995004392, 0.3564001441459434,
    0.36130677978350945, 0.3662525955988394, 0.37123768047414896, 0.3762621229909062, 0.38132601143253,
    0.3864294337870489, 0.3915724777497231, 0.3967552307256268, 0.4019777798321956, 0.40724021190173665,
    0.4125426134839036, 0.41788507084813725, 0.4232676699860715, 0.42869049661390657,
    0.4341536361747488, 0.43965717384091874, 0.44520119451622775, 0.45078578283822335,
    0.4564110231804045, 0.46207699965440685, 0.4677837961121588, 0.4735314961480093,
    0.47932018310082664, 0.4851499400560704, 0.49102084984783545, 0.49693299506087035,
    0.5028864580325684, 0.5088813208549335, 0.5149176653765213, 0.5209955732043541, 0.527115125705813,
    0.533276404010505, 0.539479489012107, 0.5457244613701866, 0.5520114015119999, 0.5583403896342677,
    0.5647115057049289, 0.5711248294648729, 0.5775804404296505, 0.584078417891164, 0.5906188409193368,
    0.5972017883637631, 0.6038273388553375, 0.6104955708078647, 0.6172065624196509, 0.6239603916750759,
    0.6307571363461467, 0.6375968739940324, 0.644479681970582, 0.6514056374198239, 0.6583748172794482,
    0.6653872982822719, 0.6724431569576873, 0.6795424696330937, 0.6866853124353132, 0.6938717612919898,
    0.7011018919329731, 0.7083757798916867, 0.7156935005064805, 0.7230551289219689, 0.7304607400903533,
    0.7379104087727307, 0.7454042095403872, 0.7529422167760778, 0.7605245046752922, 0.7681511472475069,
    0.7758222183174234, 0.7835377915261932, 0.79129794033263, 0.7991027380144087, 0.8069522576692514,
    0.8148465722161011, 0.8227857543962833, 0.8307698767746545, 0.8387990117407399, 0.8468732315098577,
    0.8549926081242336, 0.863157213454102, 0.8713671191987971, 0.8796223968878317, 0.8879231178819664,
    0.8962693533742666, 0.9046611743911491, 0.9130986517934189, 0.9215818562772945, 0.9301108583754234,
    0.9386857284578878, 0.9473065367331996, 0.955973353249286, 0.9646862478944651, 0.9734452903984123,
    0.982250550333117, 0.9911020971138297, 1.0,
];

/// A linear channel encoded to 8-bit sRGB, rounded to nearest.
#[must_use]
pub fn linear_to_srgb8(c: f64) -> u8 {
    (linear_to_srgb(c) * 255.0).round() as u8
}

impl Serialize for Color {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.serialize(s)
    }
}

impl<'de> Deserialize<'de> for Color {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(ColorVisitor)
    }
}

struct ColorVisitor;

const COLOR_EXPECTED: &str = "a colour: \"#rrggbb\" (sRGB) or [r, g, b] (linear, each 0..1)";

impl<'de> Visitor<'de> for ColorVisitor {
    type Value = Color;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(COLOR_EXPECTED)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Color, E> {
        Color::from_hex(v).ok_or_else(|| {
            E::custom(format!("`{v}` is not a colour; expected \"#rrggbb\" (six hex digits, sRGB) or [r, g, b] (linear, each 0..1)"))
        })
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Color, A::Error> {
        let mut c = [0.0; 3];
        for (i, slot) in c.iter_mut().enumerate() {
            *slot = seq.next_element::<f64>()?.ok_or_else(|| de::Error::invalid_length(i, &self))?;
        }
        if seq.next_element::<de::IgnoredAny>()?.is_some() {
            let mut n = 4;
            while seq.next_element::<de::IgnoredAny>()?.is_some() {
                n += 1;
            }
            return Err(de::Error::invalid_length(n, &self));
        }
        for (i, v) in c.iter().enumerate() {
            if !(v.is_finite() && (0.0..=1.0).contains(v)) {
                return Err(de::Error::custom(format!(
                    "the {} channel is {v}; linear colour channels must be numbers in 0..1",
                    ["red", "green", "blue"][i]
                )));
            }
        }
        Ok(Color(c))
    }
}

impl JsonSchema for Color {
    fn schema_name() -> Cow<'static, str> {
        "Color".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "description": "\"#rrggbb\" (sRGB, decoded to linear) or [r, g, b] (linear, each 0..1).",
            "anyOf": [
                { "type": "string", "pattern": "^#[0-9a-fA-F]{6}$" },
                {
                    "type": "array",
                    "items": { "type": "number", "minimum": 0.0, "maximum": 1.0 },
                    "minItems": 3,
                    "maxItems": 3
                }
            ]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_decodes_srgb() {
        assert_eq!(Color::from_hex("#000000"), Some(Color::BLACK));
        assert_eq!(Color::from_hex("#FFffFF"), Some(Color::WHITE));
        let c = Color::from_hex("#808080").unwrap();
        assert!((c.0[0] - 0.215_860_5).abs() < 1e-6, "{c:?}");
        assert_eq!(Color::from_hex("808080"), None);
        assert_eq!(Color::from_hex("#80808"), None);
        assert_eq!(Color::from_hex("#80808g"), None);
    }

    #[test]
    fn table_matches_the_formula() {
        for v in 0..=255u8 {
            let f = srgb_to_linear(f64::from(v) / 255.0);
            assert!((srgb8_to_linear(v) - f).abs() <= 8.0 * f64::EPSILON * f, "{v}");
        }
    }

    #[test]
    fn srgb_round_trip() {
        for v in 0..=255u8 {
            assert_eq!(linear_to_srgb8(srgb8_to_linear(v)), v);
        }
    }

    #[test]
    fn luminance_of_white_is_one() {
        assert!((Color::WHITE.luminance() - 1.0).abs() < 1e-12);
    }
}
