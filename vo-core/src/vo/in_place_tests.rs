//! The firmware's entry points give the VO of [`Vo::new`] and [`Vo::track`]
//! bit for bit: [`Vo::init_in`] (the VO built in its slot) and
//! [`Vo::next_frame_mut`] + [`Vo::track_in_place`] (the frame written
//! straight into the pyramid storage).

use super::*;
use crate::testscene;

type TestVo = Vo<std::vec::Vec<u8>>;

#[test]
fn in_place_frames_and_init_equal_track_on_an_image() {
    let cam = testscene::camera();
    let cfg = Config {
        grid_cell_px: 20,
        ..Config::default()
    };
    let bytes = storage_bytes(cam.width as usize, cam.height as usize);
    let mut a: std::boxed::Box<TestVo> =
        std::boxed::Box::new(Vo::new(cam, cfg, std::vec![0u8; bytes]).unwrap());
    let mut slot = std::boxed::Box::new(core::mem::MaybeUninit::<TestVo>::uninit());
    let b = Vo::init_in(&mut slot, cam, cfg, std::vec![0u8; bytes]).unwrap();
    let mut tracked = 0;
    for k in 0..60 {
        let gt = testscene::pose(k, 0.08);
        let img = testscene::render(&cam, &gt);
        let t = k as f64 * 0.05;
        let view = ImageView::new(&img, cam.width as usize, cam.height as usize).unwrap();
        let ra = a.track(view, t, Some(&gt)).unwrap().clone();
        b.next_frame_mut().unwrap().copy_from_slice(&img);
        let rb = b.track_in_place(t, Some(&gt)).unwrap().clone();
        assert_eq!(ra, rb, "tracked report of frame {k}");
        // a grid decision every other agent step, so both halves are used
        let d = if a.awaiting_decision() && k % 2 == 0 {
            Decisions {
                keyframe: Some(k % 4 == 0),
                grid_cell_px: Some(30),
            }
        } else {
            Decisions::HEURISTIC
        };
        let ra = a.decide(d).unwrap().clone();
        let rb = b.decide(d).unwrap().clone();
        assert_eq!(ra, rb, "final report of frame {k}");
        assert_eq!(
            ra.pose.to_array7().map(f64::to_bits),
            rb.pose.to_array7().map(f64::to_bits)
        );
        tracked += usize::from(ra.stage == Stage::Tracking);
    }
    assert!(tracked > 40, "tracked {tracked} frames");
    // a frame of the wrong size for the in-place buffer cannot be passed:
    // the buffer is exactly one frame
    assert_eq!(
        b.next_frame_mut().unwrap().len(),
        (cam.width * cam.height) as usize
    );
}
