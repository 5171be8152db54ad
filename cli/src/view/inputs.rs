//! The inputs of a view: the model and its stick figure, the motion and the optional reference,
//! read and (with `--on-ground`) shifted so their lowest foot point touches the ground.

use anyhow::bail;
use sim_core::Model;

use super::recording::Recording;
use crate::args::ViewArgs;
use sim_core::skeleton::Skeleton;

/// Lowest foot points farther than this from the ground are reported, m.
const GROUND_TOLERANCE_M: f64 = 0.02;

/// What a view draws.
pub struct Inputs {
    /// The model the motions are posed with.
    pub model: Model,
    /// Its drawable parts.
    pub skeleton: Skeleton,
    /// The motion.
    pub motion: Recording,
    /// The reference drawn over it, if any.
    pub reference: Option<Recording>,
}

impl Inputs {
    /// Loads the model and reads the motion and the reference of `args`.
    pub fn load(args: &ViewArgs) -> anyhow::Result<Self> {
        let model = Model::load(&args.model)?;
        let skeleton = Skeleton::new(&model);
        let mut motion = Recording::read(&model, &args.motion, "motion", args.treadmill_speed)?;
        let mut reference = args
            .reference
            .as_ref()
            .map(|path| Recording::read(&model, path, "--reference", args.treadmill_speed))
            .transpose()?;
        for recording in std::iter::once(&mut motion).chain(reference.as_mut()) {
            place_on_ground(&model, &skeleton, recording, args.on_ground)?;
        }
        Ok(Self {
            model,
            skeleton,
            motion,
            reference,
        })
    }
}

/// Shifts `recording`'s pelvis_ty so its lowest foot point touches the ground when `on_ground`;
/// otherwise says how far off the ground it is when more than [`GROUND_TOLERANCE_M`].
fn place_on_ground(
    model: &Model,
    skeleton: &Skeleton,
    recording: &mut Recording,
    on_ground: bool,
) -> anyhow::Result<()> {
    let height = recording.lowest_y(model, skeleton) - skeleton.ground_y;
    if on_ground {
        let Some(ty) = model.state_index("pelvis_ty") else {
            bail!("--on-ground: the model has no pelvis_ty coordinate to shift");
        };
        recording.trajectory.shift(ty, -height);
        eprintln!(
            "{}: pelvis_ty shifted by {:+.3} m to put the lowest foot point on the ground",
            recording.path.display(),
            -height
        );
    } else if height.abs() > GROUND_TOLERANCE_M {
        eprintln!(
            "{}: the lowest foot point is {:+.3} m from the ground (--on-ground puts it there)",
            recording.path.display(),
            height
        );
    }
    Ok(())
}
