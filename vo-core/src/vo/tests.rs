use super::*;
use crate::config::InitMode;
use crate::geometry::So3;
use crate::report::{Failure, MAX_INV_DEPTH};
use crate::testscene;
use crate::umeyama;

type TestVo = Vo<std::vec::Vec<u8>>;

fn new_vo(mut cfg: Config) -> std::boxed::Box<TestVo> {
    // debugging aid: VO_CFG="name=value,..." overrides the configuration
    if let Ok(s) = std::env::var("VO_CFG") {
        for kv in s.split(',') {
            if let Some((k, v)) = kv.split_once('=') {
                if let Ok(x) = v.parse() {
                    let _ = cfg.set(k, x);
                }
            }
        }
    }
    let cam = testscene::camera();
    std::boxed::Box::new(Vo::new(cam, cfg, std::vec![0u8; storage_bytes(376, 240)]).unwrap())
}

#[derive(Default)]
struct Run {
    est: std::vec::Vec<Vec3>,
    truth: std::vec::Vec<Vec3>,
    resets: usize,
    keyframes: usize,
    poses: std::vec::Vec<Se3>,
}

fn run(vo: &mut TestVo, frames: usize, speed: f64, dec: Decisions) -> Run {
    let mut r = Run::default();
    for k in 0..frames {
        let (gt, img) = room_frame(k, speed);
        let view = ImageView::new(&img, 376, 240).unwrap();
        let d = if vo.stage() == Stage::Tracking {
            dec
        } else {
            Decisions::HEURISTIC
        };
        let rep = vo.process(view, k as f64 * 0.05, d, Some(&gt)).unwrap();
        r.resets += (rep.stage == Stage::Lost) as usize;
        r.keyframes += rep.keyframe_inserted as usize;
        if rep.stage == Stage::Tracking {
            r.est.push(rep.pose.translation);
            r.truth.push(gt.translation);
            r.poses.push(rep.pose);
        }
    }
    r
}

fn ate(r: &Run) -> f64 {
    let s = umeyama(&r.est, &r.truth, true).unwrap();
    let se: f64 = r
        .est
        .iter()
        .zip(&r.truth)
        .map(|(e, t)| (s.transform(e) - t).norm_squared())
        .sum();
    libm::sqrt(se / r.est.len() as f64)
}

/// The default configuration with the finest grid (the test camera is
/// half the EuRoC size).
fn fine_grid() -> Config {
    Config {
        grid_cell_px: 20,
        ..Config::default()
    }
}

/// Ground truth and image of frame `k` of the test room at `speed`.
fn room_frame(k: usize, speed: f64) -> (Se3, std::vec::Vec<u8>) {
    let gt = testscene::pose(k, speed);
    let img = testscene::render(&testscene::camera(), &gt);
    (gt, img)
}

#[test]
fn track_then_decide_equals_process_and_decides_on_the_tracked_frame() {
    let cfg = fine_grid();
    let (mut a, mut b, mut c) = (new_vo(cfg), new_vo(cfg), new_vo(cfg));
    let mut open = 0;
    for k in 0..80 {
        let (gt, img) = room_frame(k, 0.08);
        let view = ImageView::new(&img, 376, 240).unwrap();
        let t = k as f64 * 0.05;
        let ra = a
            .process(view, t, Decisions::HEURISTIC, Some(&gt))
            .unwrap()
            .clone();
        // the two halves with the heuristic deciding: the same frame
        let rb = b.track(view, t, Some(&gt)).unwrap().clone();
        assert_eq!(b.awaiting_decision(), rb.is_agent_step(), "frame {k}");
        if b.awaiting_decision() {
            open += 1;
            // what a decision maker sees: the tracked frame, no keyframe
            // yet (a keyframe's window adjustment then refines the pose)
            assert!(!rb.keyframe_inserted);
            if !ra.keyframe_inserted {
                assert_eq!(rb.pose, ra.pose);
            }
            // frames since the keyframe already count this frame
            if !ra.keyframe_inserted {
                assert_eq!(rb.map_stats[1], ra.map_stats[1]);
            }
            // a bad grid size is refused and the decision stays open
            let bad = Decisions {
                keyframe: Some(true),
                grid_cell_px: Some(21),
            };
            assert_eq!(b.decide(bad).err(), Some(Error::InvalidConfig));
            assert!(b.awaiting_decision());
        }
        let rb = b.decide(Decisions::HEURISTIC).unwrap().clone();
        assert_eq!(rb, ra, "frame {k}");
        assert!(!b.awaiting_decision());
        // deciding again changes nothing
        assert_eq!(b.decide(Decisions::HEURISTIC).unwrap(), &ra);
        // never deciding: the next track lets the heuristic decide first
        let rc = c.track(view, t, Some(&gt)).unwrap();
        if !ra.keyframe_inserted {
            assert_eq!(rc.pose, ra.pose, "frame {k}");
        }
    }
    assert!(open > 50, "only {open} agent steps");
}

/// A finest cell coarsens every finer detection (the default cell and the
/// decided ones) and nothing else: requests for 20 px under a 30 px floor
/// run exactly as a VO whose cell is 30 px; a cell outside the table is
/// still refused.
#[test]
fn the_finest_cell_coarsens_finer_detections_to_it() {
    let floored = Config {
        grid_cell_px: 20,
        grid_cell_min_px: 30,
        ..fine_grid()
    };
    let plain = Config {
        grid_cell_px: 30,
        grid_cell_min_px: 0,
        ..fine_grid()
    };
    let (mut a, mut b) = (new_vo(floored), new_vo(plain));
    let mut decided = 0;
    for k in 0..40 {
        let (gt, img) = room_frame(k, 0.08);
        let view = ImageView::new(&img, 376, 240).unwrap();
        let t = k as f64 * 0.05;
        let ra = a.track(view, t, Some(&gt)).unwrap().clone();
        let rb = b.track(view, t, Some(&gt)).unwrap().clone();
        assert_eq!(ra, rb, "frame {k}");
        if !ra.is_agent_step() {
            continue;
        }
        let ask = |grid| Decisions {
            keyframe: Some(k % 3 == 0),
            grid_cell_px: Some(grid),
        };
        assert_eq!(a.decide(ask(21)).err(), Some(Error::InvalidConfig));
        let ra = a.decide(ask(20)).unwrap().clone();
        let rb = b.decide(ask(30)).unwrap().clone();
        assert_eq!(ra, rb, "frame {k}");
        assert_eq!(ra.grid_cell_px, 30);
        decided += 1;
    }
    assert!(decided > 20, "only {decided} decisions");
}

#[test]
fn reset_with_an_open_decision_keeps_the_frame_counter_running() {
    let mut vo = new_vo(fine_grid());
    let mut open_at = None;
    for k in 0..30 {
        let (gt, img) = room_frame(k, 0.08);
        let view = ImageView::new(&img, 376, 240).unwrap();
        let r = vo.track(view, k as f64 * 0.05, Some(&gt)).unwrap();
        assert_eq!(r.frame_index as usize, k);
        if open_at.is_some() {
            // the frame after the reset: initialising, next index
            assert_eq!(r.stage, Stage::Initialising);
            assert!(!vo.awaiting_decision());
            return;
        }
        if vo.awaiting_decision() {
            open_at = Some(k);
            vo.reset();
            assert!(!vo.awaiting_decision());
        }
    }
    panic!("never reached an agent step");
}

#[test]
fn a_decision_applies_to_the_frame_just_tracked() {
    let cfg = fine_grid();
    let mut vo = new_vo(cfg);
    let mut decided = 0;
    for k in 0..40 {
        let (gt, img) = room_frame(k, 0.08);
        let view = ImageView::new(&img, 376, 240).unwrap();
        let r = vo.track(view, k as f64 * 0.05, Some(&gt)).unwrap();
        if !r.is_agent_step() {
            continue;
        }
        let (kfs, frame) = (r.keyframes_in_map, r.frame_index);
        let r = vo
            .decide(Decisions {
                keyframe: Some(true),
                grid_cell_px: Some(40),
            })
            .unwrap();
        assert!(r.keyframe_inserted && r.decided_by_caller);
        assert_eq!(r.frame_index, frame);
        assert_eq!(r.grid_cell_px, 40);
        assert_eq!(r.map_stats[1], 0.0);
        assert!(r.keyframes_in_map >= kfs.min(cfg.max_keyframes - 1));
        decided += 1;
    }
    assert!(decided > 20);
}

#[test]
fn tracks_synthetic_room_with_gt_init() {
    // the test camera is half the EuRoC size: use the finest grid
    let cfg = Config {
        grid_cell_px: 20,
        ..Config::default()
    };
    let mut vo = new_vo(cfg);
    // 120 frames: the camera ends ~1 m before the back wall
    let r = run(&mut vo, 120, 0.08, Decisions::HEURISTIC);
    assert_eq!(r.resets, 0);
    assert!(r.est.len() >= 105, "tracked {}", r.est.len());
    let e = ate(&r);
    std::eprintln!(
        "synthetic room: tracked {} ATE {e:.4} m keyframes {}",
        r.est.len(),
        r.keyframes
    );
    assert!(e < 0.03, "ATE {e}");
    assert!(r.keyframes >= 3);
    let rep = vo.report();
    assert!(rep.is_agent_step());
    assert!(rep.map_stats[0] >= 40.0);
    assert!(!rep.keypoints.is_empty());
    assert!(rep
        .keypoints
        .iter()
        .all(|k| (0.0..1.0).contains(&k.u) && (0.0..1.0).contains(&k.v)));
    assert!(rep
        .keypoints
        .iter()
        .any(|k| k.inv_depth > 0.0 && k.inv_depth <= MAX_INV_DEPTH));
}

/// The switches off by default keep the room tracked as well: sparse image
/// alignment before KLT and the epipolar search for lost seeds.
#[test]
fn tracks_synthetic_room_with_sparse_alignment_and_seed_search() {
    let cfg = Config {
        grid_cell_px: 20,
        sparse_align: true,
        seed_epipolar_search: true,
        ..Config::default()
    };
    let mut vo = new_vo(cfg);
    let r = run(&mut vo, 120, 0.08, Decisions::HEURISTIC);
    assert_eq!(r.resets, 0);
    assert!(r.est.len() >= 105, "tracked {}", r.est.len());
    let e = ate(&r);
    assert!(e < 0.03, "ATE {e}");
}

#[test]
fn tracks_synthetic_room_with_own_init() {
    let cfg = Config {
        grid_cell_px: 20,
        init: InitMode::TwoView,
        ..Config::default()
    };
    let mut vo = new_vo(cfg);
    // no ground truth at all: the two-view initialisation must not need
    // it (it waits for ~1 degree of median parallax: ~30 frames here)
    let cam = testscene::camera();
    let (mut est, mut truth) = (std::vec::Vec::new(), std::vec::Vec::new());
    let mut resets = 0;
    for k in 0..120 {
        let gt = testscene::pose(k, 0.08);
        let img = testscene::render(&cam, &gt);
        let view = ImageView::new(&img, 376, 240).unwrap();
        let rep = vo
            .process(view, k as f64 * 0.05, Decisions::HEURISTIC, None)
            .unwrap();
        resets += (rep.stage == Stage::Lost) as usize;
        if rep.stage == Stage::Tracking {
            est.push(rep.pose.translation);
            truth.push(gt.translation);
        }
    }
    assert_eq!(resets, 0);
    assert!(est.len() >= 80, "tracked {}", est.len());
    let e = ate(&Run {
        est,
        truth,
        resets,
        keyframes: 0,
        poses: std::vec::Vec::new(),
    });
    std::eprintln!("synthetic room, own init: ATE {e:.4} m");
    assert!(e < 0.03, "ATE {e}");
}

#[test]
fn deterministic_bit_identical() {
    let mut a = new_vo(Config::default());
    let mut b = new_vo(Config::default());
    let ra = run(&mut a, 25, 0.08, Decisions::HEURISTIC);
    let rb = run(&mut b, 25, 0.08, Decisions::HEURISTIC);
    assert!(!ra.poses.is_empty());
    assert_eq!(ra.poses, rb.poses);
}

#[test]
fn blank_frames_fail_relocalise_then_reset() {
    let cam = testscene::camera();
    let mut vo = new_vo(Config::default());
    let _ = run(&mut vo, 20, 0.08, Decisions::HEURISTIC);
    assert_eq!(vo.stage(), Stage::Tracking);
    let blank = std::vec![255u8; 376 * 240];
    let view = ImageView::new(&blank, 376, 240).unwrap();
    let mut stages = std::vec::Vec::new();
    let mut causes = std::vec::Vec::new();
    for k in 0..7 {
        let gt = testscene::pose(20 + k, 0.08);
        let r = vo
            .process(view, 0.0, Decisions::HEURISTIC, Some(&gt))
            .unwrap();
        stages.push(r.stage);
        causes.push(r.failure);
    }
    assert_eq!(stages[0], Stage::Relocalising);
    assert!(stages.contains(&Stage::Lost), "{stages:?}");
    // the cause is reported where tracking failed and again at the reset,
    // nowhere else
    for (s, c) in stages.iter().zip(&causes).skip(1) {
        let expect = (*s == Stage::Lost).then_some(Failure::BadImage);
        assert_eq!(*c, expect, "{stages:?} {causes:?}");
    }
    assert_eq!(causes[0], Some(Failure::BadImage));
    // a good frame close to the last keyframe relocalises
    let mut vo = new_vo(Config::default());
    let _ = run(&mut vo, 20, 0.08, Decisions::HEURISTIC);
    let view = ImageView::new(&blank, 376, 240).unwrap();
    assert_eq!(
        vo.process(view, 0.0, Decisions::HEURISTIC, None)
            .unwrap()
            .stage,
        Stage::Relocalising
    );
    let gt = testscene::pose(19, 0.08);
    let img = testscene::render(&cam, &gt);
    let rep = vo
        .process(
            ImageView::new(&img, 376, 240).unwrap(),
            0.0,
            Decisions::HEURISTIC,
            None,
        )
        .unwrap();
    assert_eq!(rep.stage, Stage::Tracking);
    assert_eq!(rep.previous_stage, Stage::Relocalising);
}

#[test]
fn jump_and_noise_frames_do_not_panic() {
    let cam = testscene::camera();
    let mut vo = new_vo(Config::default());
    let _ = run(&mut vo, 15, 0.08, Decisions::HEURISTIC);
    let far = Se3::new(
        So3::exp(&Vec3::new(0.0, 1.5, 0.0)),
        Vec3::new(2.0, 0.0, 4.0),
    );
    let img = testscene::render(&cam, &far);
    let rep = vo
        .process(
            ImageView::new(&img, 376, 240).unwrap(),
            0.0,
            Decisions::HEURISTIC,
            Some(&far),
        )
        .unwrap();
    assert_ne!(rep.stage, Stage::Tracking);
    let mut s = 1u32;
    let noise: std::vec::Vec<u8> = (0..376 * 240)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            s as u8
        })
        .collect();
    for _ in 0..8 {
        vo.process(
            ImageView::new(&noise, 376, 240).unwrap(),
            0.0,
            Decisions::HEURISTIC,
            Some(&far),
        )
        .unwrap();
    }
    // wrong sizes and bad decisions are errors, not panics
    let small = [0u8; 200 * 100];
    assert_eq!(
        vo.process(
            ImageView::new(&small, 200, 100).unwrap(),
            0.0,
            Decisions::HEURISTIC,
            None
        )
        .unwrap_err(),
        Error::ImageSizeMismatch
    );
    let bad = Decisions {
        keyframe: None,
        grid_cell_px: Some(21),
    };
    assert_eq!(
        vo.process(ImageView::new(&noise, 376, 240).unwrap(), 0.0, bad, None)
            .unwrap_err(),
        Error::InvalidConfig
    );
}

#[test]
fn gt_init_needs_ground_truth() {
    let mut vo = new_vo(Config::default());
    let img = testscene::render(&testscene::camera(), &Se3::identity());
    let e = vo.process(
        ImageView::new(&img, 376, 240).unwrap(),
        0.0,
        Decisions::HEURISTIC,
        None,
    );
    assert_eq!(e.unwrap_err(), Error::MissingGroundTruth);
}

#[test]
fn keyframe_decisions_change_the_map() {
    let mut every = new_vo(Config::default());
    let re = run(
        &mut every,
        30,
        0.08,
        Decisions {
            keyframe: Some(true),
            grid_cell_px: Some(20),
        },
    );
    let mut never = new_vo(Config::default());
    let rn = run(
        &mut never,
        30,
        0.08,
        Decisions {
            keyframe: Some(false),
            grid_cell_px: None,
        },
    );
    assert!(re.keyframes > 20, "{}", re.keyframes);
    assert_eq!(rn.keyframes, 1);
    assert!(every.report().decided_by_caller);
    assert_eq!(every.report().grid_cell_px, 20);
    assert!(every.report().keyframes_in_map as usize <= Config::default().max_keyframes as usize);
    // never inserting keyframes starves the map of new landmarks
    assert!(
        never.stage() != Stage::Tracking
            || never.report().map_stats[0] < every.report().map_stats[0]
    );
}

#[test]
fn map_stats_layout() {
    let mut vo = new_vo(Config::default());
    let _ = run(&mut vo, 12, 0.08, Decisions::HEURISTIC);
    let r = vo.report();
    assert_eq!(r.stage, Stage::Tracking);
    // quaternions of the three relative poses are unit
    for at in [2usize, 10, 17] {
        let q = &r.map_stats[at + 3..at + 7];
        let n: f32 = q.iter().map(|v| v * v).sum();
        assert!((n - 1.0).abs() < 1e-4, "{at} {q:?}");
    }
    assert!(r.map_stats[9] >= r.map_stats[1]);
    assert!(STATE_BYTES > 0 && vo.state_bytes() > STATE_BYTES);
    std::eprintln!(
        "state bytes: {STATE_BYTES} without images; storage for 752x480 {}, max {MAX_STORAGE_BYTES}",
        storage_bytes(752, 480)
    );
}

#[test]
fn reset_restarts_initialisation() {
    let mut vo = new_vo(Config::default());
    let _ = run(&mut vo, 12, 0.08, Decisions::HEURISTIC);
    vo.reset();
    assert_eq!(vo.stage(), Stage::Initialising);
    let r = run(&mut vo, 12, 0.08, Decisions::HEURISTIC);
    assert!(!r.est.is_empty());
}

/// Frame `k` of a drive straight down the test room along the optical
/// axis (`step` metres a frame): the driving case, where the tracks near the
/// focus of expansion barely move.
fn forward_frame(k: usize, step: f64) -> (Se3, std::vec::Vec<u8>) {
    let gt = Se3::new(So3::identity(), Vec3::new(0.1, 0.0, step * k as f64));
    (gt, testscene::render(&testscene::camera(), &gt))
}

/// First tracking frame, seeds promoted to landmarks while tracking, and
/// the run over `frames` frames of forward motion.
fn forward_run(cfg: Config, frames: usize) -> (Option<usize>, usize, Run) {
    let mut vo = new_vo(cfg);
    let mut first = None;
    let mut promoted = 0usize;
    let mut r = Run::default();
    for k in 0..frames {
        let (gt, img) = forward_frame(k, 0.12);
        let view = ImageView::new(&img, 376, 240).unwrap();
        let rep = vo
            .process(view, k as f64 * 0.1, Decisions::HEURISTIC, Some(&gt))
            .unwrap();
        r.resets += (rep.stage == Stage::Lost) as usize;
        if rep.stage == Stage::Tracking {
            first.get_or_insert(k);
            promoted += rep.promoted as usize;
            r.est.push(rep.pose.translation);
            r.truth.push(gt.translation);
        }
    }
    (first, promoted, r)
}

#[test]
fn forward_motion_initialises_by_parallax_within_five_frames() {
    let (first, _, r) = forward_run(fine_grid(), 30);
    std::eprintln!(
        "forward motion: tracking from frame {first:?}, {} resets, {} tracked",
        r.resets,
        r.est.len()
    );
    assert!(
        first.is_some_and(|f| f <= 5),
        "first tracked frame {first:?}"
    );
    assert_eq!(r.resets, 0);
    assert!(r.est.len() >= 24, "tracked {}", r.est.len());
    let e = ate(&r);
    assert!(e < 0.03, "ATE {e}");
    // the median-disparity rule alone starts far later on the same frames
    let disparity_only = Config {
        init_min_parallax_deg: 90.0,
        ..fine_grid()
    };
    let (late, _, _) = forward_run(disparity_only, 30);
    assert!(
        late.is_none_or(|f| f > 5 + 3),
        "disparity rule from {late:?}"
    );
}

#[test]
fn a_short_blackout_relocalises_in_the_same_map() {
    // 40 frames tracked, 3 blank frames (a tunnel, a covered lens), then
    // the trajectory goes on: relocalised against the recent keyframes, no
    // reset, and one Sim3 fits the poses before and after (same scale)
    let mut vo = new_vo(fine_grid());
    let blank = std::vec![255u8; 376 * 240];
    let (mut before, mut after) = (std::vec::Vec::new(), std::vec::Vec::new());
    let (mut resets, mut recovered) = (0, 0);
    for k in 0..70 {
        let (gt, img) = room_frame(k, 0.08);
        let dark = (40..43).contains(&k);
        let img = if dark { &blank } else { &img };
        let view = ImageView::new(img, 376, 240).unwrap();
        let rep = vo
            .process(view, k as f64 * 0.05, Decisions::HEURISTIC, Some(&gt))
            .unwrap();
        if k == 40 {
            assert_eq!(rep.stage, Stage::Relocalising);
            assert_eq!(rep.failure, Some(Failure::BadImage));
        }
        resets += (rep.stage == Stage::Lost) as usize;
        recovered +=
            (rep.stage == Stage::Tracking && rep.previous_stage == Stage::Relocalising) as usize;
        if rep.stage == Stage::Tracking {
            let side = if k < 40 { &mut before } else { &mut after };
            side.push((rep.pose.translation, gt.translation));
        }
    }
    assert_eq!(resets, 0);
    assert_eq!(recovered, 1);
    assert!(
        after.len() >= 25,
        "tracked {} after the blackout",
        after.len()
    );
    // the alignment of the frames before the blackout also fits those after
    let (e, t): (std::vec::Vec<Vec3>, std::vec::Vec<Vec3>) = before.iter().copied().unzip();
    let s = umeyama(&e, &t, true).unwrap();
    let err = |v: &[(Vec3, Vec3)]| {
        let se: f64 = v
            .iter()
            .map(|(e, t)| (s.transform(e) - t).norm_squared())
            .sum();
        libm::sqrt(se / v.len() as f64)
    };
    let (eb, ea) = (err(&before), err(&after));
    std::eprintln!("blackout: ATE before {eb:.4} m, after (same alignment) {ea:.4} m");
    // 0.04 m without the window adjustment, 0.05-0.08 m with it (the
    // drift of the 27 frames after); a pose relocalised off the map would
    // be metres off the room's 2 m of travel
    assert!(ea < 0.1, "after the blackout {ea} m (before {eb} m)");
}

/// Frame `k` of a move-then-turn: 15 frames sideways and forward (to
/// initialise), then a turn on the spot at 1.5 degrees a frame.
fn turn_frame(k: usize) -> Se3 {
    let m = k.min(15) as f64;
    let turn = k.saturating_sub(15) as f64 * 1.5f64.to_radians();
    Se3::new(
        So3::exp(&Vec3::new(0.0, turn, 0.0)),
        Vec3::new(0.03 * m, 0.0, 0.04 * m),
    )
}

/// Frames tracked, resets and the largest rotation error (degrees).
fn turn_run(cfg: Config, frames: usize) -> (usize, usize, f64) {
    let mut vo = new_vo(cfg);
    let (mut tracked, mut resets, mut worst) = (0, 0, 0.0f64);
    let mut first: Option<(Se3, Se3)> = None;
    for k in 0..frames {
        let gt = turn_frame(k);
        let img = testscene::render(&testscene::camera(), &gt);
        let view = ImageView::new(&img, 376, 240).unwrap();
        let rep = vo
            .process(view, k as f64 * 0.05, Decisions::HEURISTIC, Some(&gt))
            .unwrap();
        resets += (rep.stage == Stage::Lost) as usize;
        if rep.stage == Stage::Tracking {
            tracked += 1;
            // rotation relative to the first tracked frame, estimate vs truth
            let (e0, g0) = *first.get_or_insert((rep.pose, gt));
            let de = e0.rotation.inverse() * rep.pose.rotation;
            let dg = g0.rotation.inverse() * gt.rotation;
            let err = (dg.inverse() * de).log().norm().to_degrees();
            worst = worst.max(err);
        }
    }
    (tracked, resets, worst)
}

#[test]
fn rotation_only_motion_keeps_tracking_against_the_map() {
    // 15 + 45 frames: a 67-degree turn, the initial map leaves the view
    let (tracked, resets, worst) = turn_run(fine_grid(), 60);
    std::eprintln!(
        "turn on the spot: tracked {tracked}/60, {resets} resets, rotation error <= {worst:.2} deg"
    );
    assert_eq!(resets, 0);
    assert!(tracked >= 50, "tracked {tracked}");
    assert!(worst < 2.0, "rotation error {worst} deg");
    // without the rotation-only fallback the same turn is lost
    let (t_off, r_off, _) = turn_run(
        Config {
            rotation_fallback: false,
            ..fine_grid()
        },
        60,
    );
    std::eprintln!("without the fallback: tracked {t_off}/60, {r_off} resets");
    assert!(r_off > 0 || t_off < tracked, "{t_off} {r_off}");
}

/// Direct seed triangulation (and the anchor view in the structure
/// refinement) on the forward drive: seeds become landmarks once their
/// rays span the angle, more of them than the filter alone promotes, and
/// the drive keeps tracking as accurately.
#[test]
fn forward_drive_with_direct_seed_triangulation() {
    let (_, base, rb) = forward_run(fine_grid(), 30);
    let cfg = Config {
        seed_triangulation_deg: 3.0,
        structure_anchor_view: true,
        ..fine_grid()
    };
    let (_, direct, r) = forward_run(cfg, 30);
    std::eprintln!(
        "forward drive: promoted {base} (filter) -> {direct} (direct), tracked {} -> {}",
        rb.est.len(),
        r.est.len()
    );
    assert!(direct > base, "promoted {base} -> {direct}");
    assert_eq!(r.resets, 0);
    assert!(r.est.len() >= rb.est.len(), "tracked {}", r.est.len());
    let e = ate(&r);
    assert!(e < 0.03, "ATE {e}");
}

/// The window bundle adjustment on the forward drive and the room flight:
/// no reset, the drive at least as accurate as with the structure-only
/// refinement alone (2.2 -> 1.9 cm), the flight within 3 cm (1.6 -> 1.7).
#[test]
fn window_adjustment_keeps_forward_drive_and_flight_accurate() {
    let off = Config {
        local_ba_iterations: 0,
        ..fine_grid()
    };
    let (_, _, r_off) = forward_run(off, 30);
    let (_, _, r_on) = forward_run(fine_grid(), 30);
    let mut vo_off = new_vo(off);
    let f_off = run(&mut vo_off, 120, 0.08, Decisions::HEURISTIC);
    let mut vo_on = new_vo(fine_grid());
    let f_on = run(&mut vo_on, 120, 0.08, Decisions::HEURISTIC);
    std::eprintln!(
        "forward drive ATE {:.4} -> {:.4} m ({} -> {} tracked); room flight {:.4} -> {:.4} m ({} -> {} tracked, {} -> {} keyframes)",
        ate(&r_off),
        ate(&r_on),
        r_off.est.len(),
        r_on.est.len(),
        ate(&f_off),
        ate(&f_on),
        f_off.est.len(),
        f_on.est.len(),
        f_off.keyframes,
        f_on.keyframes
    );
    assert_eq!(r_on.resets, 0);
    assert_eq!(f_on.resets, 0);
    assert!(ate(&r_on) <= ate(&r_off), "forward drive");
    assert!(ate(&f_on) < 0.03, "room flight");
}
