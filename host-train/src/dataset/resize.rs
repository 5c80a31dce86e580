//! Area-averaging resize of greyscale frames (`rlvo record --resize`,
//! `rlvo run --resize`, [`super::Sequence::resized`]).

use super::GrayImage;

/// Area weights of source samples for each of `dst` output samples (1-D):
/// output `i` covers source interval `[i, i + 1) * src / dst`.
fn area_weights(src: u32, dst: u32) -> Vec<Vec<(usize, f32)>> {
    let scale = src as f64 / dst as f64;
    (0..dst)
        .map(|i| {
            let a = i as f64 * scale;
            let b = (i + 1) as f64 * scale;
            let mut w = Vec::new();
            let mut s = a.floor() as usize;
            while (s as f64) < b && s < src as usize {
                let lo = a.max(s as f64);
                let hi = b.min((s + 1) as f64);
                if hi > lo {
                    w.push((s, ((hi - lo) / scale) as f32));
                }
                s += 1;
            }
            w
        })
        .collect()
}

/// Resize a greyscale image to `w x h` by area averaging (exact box filter,
/// so downscaling does not alias; upscaling replicates pixels).
pub fn resize_area(img: &GrayImage, w: u32, h: u32) -> GrayImage {
    if img.width == w && img.height == h {
        return img.clone();
    }
    let wx = area_weights(img.width, w);
    let wy = area_weights(img.height, h);
    let sw = img.width as usize;
    // horizontal pass into f32 rows, then vertical
    let rows: Vec<f32> = (0..img.height as usize)
        .flat_map(|y| {
            let row = &img.data[y * sw..(y + 1) * sw];
            wx.iter()
                .map(move |ws| ws.iter().map(|&(x, k)| row[x] as f32 * k).sum::<f32>())
        })
        .collect();
    let mut data = Vec::with_capacity(w as usize * h as usize);
    for ws in &wy {
        for x in 0..w as usize {
            let v: f32 = ws.iter().map(|&(y, k)| rows[y * w as usize + x] * k).sum();
            data.push(v.round().clamp(0.0, 255.0) as u8);
        }
    }
    GrayImage {
        width: w,
        height: h,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_resize_averages_blocks() {
        let img = GrayImage {
            width: 4,
            height: 2,
            data: vec![0, 100, 200, 255, 10, 30, 50, 70],
        };
        let r = resize_area(&img, 2, 1);
        assert_eq!(r.data, vec![35, 144]); // (0+100+10+30)/4, (200+255+50+70)/4
        let r = resize_area(&img, 3, 2); // fractional footprints keep the mean
        let mean = |d: &[u8]| d.iter().map(|&v| v as f64).sum::<f64>() / d.len() as f64;
        assert!((mean(&r.data) - mean(&img.data)).abs() < 1.0);
    }
}

#[cfg(test)]
mod sequence_tests {
    use crate::dataset::tests::{grey, kitti_fixture};
    use crate::dataset::{resize_area, Sequence};
    use crate::testutil::TempDir;

    #[test]
    fn cropped_then_resized_sequence_cuts_scales_and_keeps_the_poses() {
        let dir = TempDir::new("ds_crop");
        let seq_dir = kitti_fixture(dir.path());
        let full = Sequence::open(&seq_dir, None).unwrap();
        let seq = Sequence::open(&seq_dir, None)
            .unwrap()
            .cropped(4, 2, 24, 18)
            .unwrap();
        let c = seq.camera();
        assert_eq!((c.width, c.height, c.cx, c.cy), (24, 18, 11.5, 9.5));
        assert_eq!((c.fx, c.fy), (30.0, 31.0));
        let img = seq.image(3).unwrap();
        let whole = grey(3, 32, 24);
        assert_eq!(img.data[0], whole.data[2 * 32 + 4]);
        assert_eq!(img.data[18 * 24 - 1], whole.data[19 * 32 + 27]);
        let small = seq.resized(12, 9).unwrap();
        let c = small.camera();
        assert_eq!((c.width, c.height, c.fx, c.fy), (12, 9, 15.0, 15.5));
        assert_eq!(small.image(3).unwrap(), resize_area(&img, 12, 9));
        for i in 0..small.len() {
            assert_eq!(small.ground_truth(i), full.ground_truth(i));
        }
        // a window outside the frames, an empty one, or a crop after a
        // resize are refused with the sequence named
        for (x, y, w, h) in [(10, 0, 24, 24), (0, 0, 0, 5)] {
            let e = Sequence::open(&seq_dir, None)
                .unwrap()
                .cropped(x, y, w, h)
                .unwrap_err();
            assert!(e.to_string().contains("crop window"), "{e}");
        }
        let e = Sequence::open(&seq_dir, None)
            .unwrap()
            .resized(16, 12)
            .unwrap()
            .cropped(0, 0, 8, 8)
            .unwrap_err();
        assert!(e.to_string().contains("crop before resizing"), "{e}");
        assert!(Sequence::open(&seq_dir, None)
            .unwrap()
            .resized(0, 9)
            .is_err());
    }
}
