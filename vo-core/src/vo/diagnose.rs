//! Diagnostics, not a check: per-frame tracking state against ground truth on
//! the synthetic room (reprojection of the landmarks under the estimated and
//! the true pose, pose error split into rotation / translation axes, radius
//! of the landmarks around the principal point). Run with
//! `FRAMES=110 SPEED=0.08 VO_CFG=name=value,.. cargo test -p vo-core --lib
//! diagnose_long_run -- --ignored --nocapture`.

use super::feature::Kind;
use super::*;
use crate::optimize::reprojection_error;
use crate::testscene;

#[test]
#[ignore]
fn diagnose_long_run() {
    let cam = testscene::camera();
    let mut cfg = Config {
        grid_cell_px: 20,
        ..Config::default()
    };
    if let Ok(s) = std::env::var("VO_CFG") {
        for kv in s.split(',') {
            if let Some((k, v)) = kv.split_once('=') {
                if let Ok(x) = v.parse() {
                    let _ = cfg.set(k, x);
                }
            }
        }
    }
    let frames: usize = std::env::var("FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(110);
    let speed: f64 = std::env::var("SPEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.08);
    let mut vo: std::boxed::Box<Vo<std::vec::Vec<u8>>> =
        std::boxed::Box::new(Vo::new(cam, cfg, std::vec![0u8; storage_bytes(376, 240)]).unwrap());
    let mut gts: std::vec::Vec<Se3> = std::vec::Vec::new();
    let mut scale: Option<f64> = None;
    let mut world: Option<usize> = None;
    for k in 0..frames {
        let gt = testscene::pose(k, speed);
        let img = testscene::render(&cam, &gt);
        let view = ImageView::new(&img, 376, 240).unwrap();
        let rep = vo
            .process(view, k as f64 * 0.05, Decisions::HEURISTIC, Some(&gt))
            .unwrap()
            .clone();
        gts.push(gt);
        if vo.st.stage != Stage::Tracking {
            scale = None;
            world = None;
        } else if world.is_none() {
            // the map's world frame is the first keyframe of this
            // initialisation; later keyframes drop out of the window
            world = vo.st.keyframes.first().map(|k| k.frame as usize);
        }
        if vo.st.stage == Stage::Tracking {
            if let Some(f0) = world {
                let g0 = gts[f0];
                let rel = g0.inverse() * gt;
                let sc = vo.st.pose.translation.norm() / rel.translation.norm().max(1e-9);
                if scale.is_none() {
                    scale = Some(sc);
                }
                let s = scale.unwrap();
                let t_cw = Se3::new(rel.rotation, rel.translation * s).inverse();
                let (mut ei, mut ep) = (std::vec::Vec::new(), std::vec::Vec::new());
                let (mut eig, mut epv) = (std::vec::Vec::new(), std::vec::Vec::new());
                for f in vo.st.features.iter().filter(|f| f.kind == Kind::Landmark) {
                    let e = reprojection_error(&cam, &t_cw, &f.point, &f.px).unwrap_or(99.0);
                    let ev = reprojection_error(&cam, &vo.st.pose.inverse(), &f.point, &f.px)
                        .unwrap_or(99.0);
                    if f.seed.updates > 0 {
                        ep.push(e);
                        epv.push(ev);
                    } else {
                        ei.push(ev);
                        eig.push(e);
                    }
                }
                ei.sort_by(|a, b| a.total_cmp(b));
                ep.sort_by(|a, b| a.total_cmp(b));
                eig.sort_by(|a, b| a.total_cmp(b));
                epv.sort_by(|a, b| a.total_cmp(b));
                let m = |v: &std::vec::Vec<f64>| v.get(v.len() / 2).copied().unwrap_or(-1.0);
                let perr =
                    (vo.st.pose.inverse() * Se3::new(rel.rotation, rel.translation * s)).log();
                let ge = t_cw.inverse();
                if k == 52 {
                    let q = vo.st.pose.rotation.quaternion_xyzw();
                    std::eprintln!(
                        "    est q {:?} norm {}",
                        q,
                        q.iter().map(|v| v * v).sum::<f64>()
                    );
                    let v = Vec3::new(0.3, -0.2, 1.0);
                    std::eprintln!(
                        "    act {:?} matrix {:?}",
                        vo.st.pose.rotation.act(&v).as_slice(),
                        (vo.st.pose.rotation.matrix() * v).as_slice()
                    );
                    for f in vo
                        .st
                        .features
                        .iter()
                        .filter(|f| f.kind == Kind::Landmark)
                        .take(8)
                    {
                        let a = cam.project(&t_cw.transform(&f.point));
                        let b = cam.project(&vo.st.pose.inverse().transform(&f.point));
                        std::eprintln!(
                            "    lm px {:?} gt-proj {:?} est-proj {:?} point {:?}",
                            f.px.as_slice(),
                            a.map(|v| (v.x, v.y)),
                            b.map(|v| (v.x, v.y)),
                            f.point.as_slice()
                        );
                    }
                }
                std::eprintln!(
                    "   est t {:?} r {:?}\n   gt  t {:?} r {:?}",
                    vo.st.pose.translation.as_slice(),
                    vo.st.pose.rotation.log().as_slice(),
                    ge.translation.as_slice(),
                    ge.rotation.log().as_slice()
                );
                std::eprintln!(
                    "   init-lm under gt {:.2}  promoted-lm under est {:.2}",
                    m(&eig),
                    m(&epv)
                );
                std::eprintln!("   gt: scale now {:.3} init-lm {} med {:.2} promoted-lm {} med {:.2} pose err t {:.4} r {:.4}",
                    sc / s, ei.len(), m(&ei), ep.len(), m(&ep),
                    Vec3::new(perr[0], perr[1], perr[2]).norm(), Vec3::new(perr[3], perr[4], perr[5]).norm());
                let spread: std::vec::Vec<f64> = vo
                    .st
                    .features
                    .iter()
                    .filter(|f| f.kind == Kind::Landmark)
                    .map(|f| (f.px - Vec2::new(cam.cx, cam.cy)).norm())
                    .collect();
                let mut sp = spread.clone();
                sp.sort_by(|a, b| a.total_cmp(b));
                std::eprintln!(
                    "   rot err xyz {:.4} {:.4} {:.4} trans {:.4} {:.4} {:.4} lm radius med {:.0}",
                    perr[3],
                    perr[4],
                    perr[5],
                    perr[0],
                    perr[1],
                    perr[2],
                    sp.get(sp.len() / 2).copied().unwrap_or(0.0)
                );
            }
        }
        std::eprintln!(
            "k {k} stage {:?} tracked {} inl {} lost {} kf {} lm {} prom {} drop {}",
            rep.stage,
            rep.tracked,
            rep.inliers,
            rep.lost,
            rep.keyframe_inserted,
            rep.map_stats[0],
            rep.promoted,
            rep.seeds_dropped
        );
    }
}
