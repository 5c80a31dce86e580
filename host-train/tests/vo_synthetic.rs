//! The VO on a hard random synthetic sequence (training photometrics: noise,
//! blur, exposure changes), where its depth filter has to keep the map fed.

use host_train::runner::{run_vo, BuiltinPolicy, RenderedFrames};
use host_train::synth::{SynthSequence, SynthSpec, WorldFamily};

/// `seed_starving_relax`: while fewer than twice the tracking minimum of
/// landmarks are inliers, seeds are promoted at twice the convergence
/// bounds. On this hall sequence (one of the VO's eight hard random
/// benchmark sequences) the strict bounds let the map starve one more time:
/// 2 resets, 278 of 300 frames tracking, against 1 reset and 285 with the
/// relaxation.
#[test]
fn a_starving_map_takes_its_seeds_early_and_resets_less() {
    let spec = SynthSpec::training(WorldFamily::Hall, 900_102, 300).unwrap();
    let frames = RenderedFrames::new(&SynthSequence::new(spec).unwrap(), None).unwrap();
    let run = |relax: f64| {
        let config = vo_core::Config {
            seed_starving_relax: relax,
            ..vo_core::Config::default()
        };
        let out = run_vo(&frames, config, &mut BuiltinPolicy::Heuristic, None, false).unwrap();
        let tracked = out
            .rows
            .iter()
            .filter(|r| r.stage == vo_core::Stage::Tracking)
            .count();
        eprintln!("relax {relax}: {} resets, {tracked} tracked", out.resets);
        (out.resets, tracked)
    };
    let (strict, relaxed) = (
        run(1.0),
        run(vo_core::Config::default().seed_starving_relax),
    );
    assert!(relaxed.0 < strict.0, "resets {relaxed:?} vs {strict:?}");
    assert!(relaxed.1 > strict.1, "tracked {relaxed:?} vs {strict:?}");
}
