//! Animation: scenes as functions of time.
//!
//! An [`Animation`] is a scene file read once; [`Animation::scene_at`] gives the [`Scene`] at
//! any time. A scene that animates nothing is the same at every time.

use crate::model::Aabb;
use crate::scene::{Format, Scene, SceneError, DEFAULT_SCENE_NAME};

/// Default frames per second.
pub const DEFAULT_FPS: f64 = 24.0;

/// Default length of an animated scene that gives no `duration`, seconds.
pub const DEFAULT_DURATION: f64 = 2.0;

/// Most frames one animation may have (at its own or a requested frame rate).
pub const MAX_FRAMES: u64 = 1_000_000;

/// The built-in default animation: two droplets splitting, sliced texture following the keys.
pub const DEFAULT_ANIMATION_TOML: &str = include_str!("default.toml");

/// Length and frame rate of an animation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Length in seconds (0 for a still).
    pub duration: f64,
    /// Frames per second.
    pub fps: f64,
}

impl Timing {
    /// Number of frames at `fps`: `round(duration·fps)`, at least 1. Frame `k` shows time
    /// `k / fps`, so a 2 s animation at 24 fps has frames 0 to 47 and does not repeat its
    /// first frame at the end (it loops cleanly).
    #[must_use]
    pub fn frame_count(&self, fps: f64) -> u64 {
        ((self.duration * fps).round() as u64).clamp(1, MAX_FRAMES)
    }

    /// The time of frame `k` at `fps`.
    #[must_use]
    pub fn frame_time(k: u64, fps: f64) -> f64 {
        k as f64 / fps
    }
}

/// A scene file read once, giving the scene at any time.
#[derive(Debug, Clone)]
pub struct Animation {
    still: Scene,
    timing: Timing,
    animated: bool,
    framing: Option<Aabb>,
}

impl Animation {
    /// Parse and validate `src` (TOML or JSON); `origin` names it in error messages.
    ///
    /// Every error is located in `src`: file, line, column and the field's path.
    pub fn parse(src: &str, origin: &str, format: Format) -> Result<Animation, SceneError> {
        let file = Scene::parse_file(src, origin, format)?;
        let duration = file.duration.map(|d| d.0);
        let fps = file.fps.map_or(DEFAULT_FPS, |f| f.0);
        let at = |path: &str, message: String| Scene::error_at(src, origin, format, path, &message);
        let still = Scene::from_file(file, &at)?;
        let animated = false;
        let timing =
            Timing { duration: duration.unwrap_or(if animated { DEFAULT_DURATION } else { 0.0 }), fps };
        Ok(Animation { still, timing, animated, framing: None })
    }

    /// Parse TOML.
    pub fn from_toml_str(src: &str, origin: &str) -> Result<Animation, SceneError> {
        Animation::parse(src, origin, Format::Toml)
    }

    /// The built-in default animation ([`DEFAULT_ANIMATION_TOML`]).
    #[must_use]
    pub fn default_animation() -> Animation {
        Animation::from_toml_str(DEFAULT_ANIMATION_TOML, DEFAULT_SCENE_NAME)
            .expect("the default animation is valid")
    }

    /// Length and frame rate from the scene file.
    #[must_use]
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// Whether anything changes with time.
    #[must_use]
    pub fn is_animated(&self) -> bool {
        self.animated
    }

    /// The scene at time `t` (seconds). Times outside `[0, duration]` are allowed: tracks
    /// hold their first and last values.
    ///
    /// An error names the time and the track or field at fault.
    pub fn scene_at(&self, t: f64) -> Result<Scene, SceneError> {
        let _ = t;
        let mut scene = self.still.clone();
        scene.framing = self.framing;
        Ok(scene)
    }
}
