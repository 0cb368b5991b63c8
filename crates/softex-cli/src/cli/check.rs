//! `softex check`: validate a scene file and summarise it in one line on standard output.

use softex_cli::{load, CliError};

use super::args::SceneArgs;

/// Run `softex check`.
pub fn run(args: &SceneArgs) -> Result<(), CliError> {
    let (name, anim) = load::load_animation(args.scene.as_deref())?;
    let scene = anim.scene_at(args.time)?;
    let timing = anim.timing();
    let animated = if anim.is_animated() {
        // The limits `animate` applies at the scene's own frame rate, with its error.
        let frames = timing.frames(timing.fps).map_err(|m| CliError::new(&name, m))?;
        format!(", animated: {} s at {} fps ({frames} frames)", timing.duration, timing.fps)
    } else {
        String::new()
    };
    println!("{name}: ok: {}{animated}", scene.summary());
    Ok(())
}
