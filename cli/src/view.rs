//! `gait view`: a motion at a glance. A filmstrip of stick figures (the motion in red, a
//! reference in green, right side dark and left side light, muscles coloured from blue at
//! activation 0 to red at 1) above the joint-angle curves, as SVG or PNG.
//!
//! Each figure is drawn in its own panel, centred on its pelvis, so the filmstrip reads left to
//! right whatever the progression; the ground marks under each figure (every 0.1 m, labelled
//! every 0.5 m) move with the pelvis's forward position, so a treadmill recording
//! (`--treadmill-speed`) or an overground walk shows its progress.
//!
//! The stages of [`run`], one module each: [`inputs`] reads the model and the motions,
//! [`filmstrip`] samples the frames, [`layout`] sizes the page, [`header`], [`filmstrip`] (with
//! [`panel`]) and [`curves`] (with [`plot`]) draw, [`output`] writes SVG or PNG ([`raster`]).

mod curves;
mod filmstrip;
mod header;
mod inputs;
mod layout;
mod output;
mod palette;
mod panel;
pub(crate) mod plot;
mod raster;
mod recording;
pub(crate) mod svg;

use crate::args::ViewArgs;
use filmstrip::Filmstrip;
use inputs::Inputs;
use layout::Layout;
use svg::Svg;

/// Most figures in a filmstrip (the range of `--frames`).
pub(crate) const MAX_FRAMES: usize = 200;

/// Runs `gait view`: reads the inputs, samples the frames, lays out the page, draws the header,
/// the filmstrip and the joint-angle curves, and writes the drawing.
pub fn run(args: &ViewArgs) -> anyhow::Result<()> {
    let format = output::output_format(&args.out)?;
    let inputs = Inputs::load(args)?;
    let strip = Filmstrip::sample(&inputs, args.start, args.end, args.frames)?;
    let groups = curves::coordinate_groups(&inputs.model);
    let ground_y = inputs.skeleton.ground_y;
    let layout = Layout::new(strip.extent(ground_y), ground_y, strip.len(), groups.len());
    let mut svg = Svg::new(layout.width, layout.height);
    header::draw(&mut svg, &inputs, &strip, args.treadmill_speed);
    strip.draw(&mut svg, &layout);
    curves::draw(&mut svg, &layout, &groups, &inputs, &strip);
    output::write(&svg.finish(), format, &args.out)?;
    eprintln!(
        "wrote {} ({} frames of {}{})",
        args.out.display(),
        strip.len(),
        inputs.motion.name,
        inputs
            .reference
            .as_ref()
            .map(|r| format!(", reference {}", r.name))
            .unwrap_or_default()
    );
    Ok(())
}
