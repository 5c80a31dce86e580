//! Timestamped camera trajectories and their file formats.
//!
//! - TUM: one pose a line, `t tx ty tz qx qy qz qw`, exactly 8 columns.
//! - KITTI: one pose a line, 12 values, the row-major 3x4 matrix `[R | t]`;
//!   timestamps come from a separate `times.txt` (one number a line) or are
//!   the frame index.
//! - EuRoC ground-truth CSV (`state_groundtruth_estimate0/data.csv`):
//!   `t[ns], px, py, pz, qw, qx, qy, qz, ...` (extra columns ignored).
//!
//! Poses are `T_world_cam` (or `T_world_body` for EuRoC body files). Every
//! reader rejects bad input with a typed [`Error`] naming file and line:
//! wrong column count, non-numbers, NaN/inf, non-unit quaternions, matrices
//! that are not rotations, and timestamps that do not strictly increase.

use std::fmt::Write as _;
use std::path::Path;

use vo_core::{Se3, So3, Vec3};

use crate::error::{Error, Result};
use crate::textfile::{data_lines, parse_exact, parse_f64, parse_ns, read_to_string, Monotonic};

/// Quaternions in files must have `|norm - 1|` at most this (files print
/// about 6 digits, so real data is within ~1e-6).
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Rotation matrices in files must have `max |R^T R - I|` at most this.
pub const ROTATION_ORTHONORMALITY_TOLERANCE: f64 = 1e-3;

/// A trajectory file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TrajectoryFormat {
    /// `t tx ty tz qx qy qz qw` lines.
    #[default]
    Tum,
    /// 12 values a line (row-major 3x4).
    Kitti,
    /// EuRoC ASL ground-truth CSV (nanosecond stamps, `p xyz`, `q wxyz`).
    Euroc,
}

impl std::str::FromStr for TrajectoryFormat {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "tum" => Ok(Self::Tum),
            "kitti" => Ok(Self::Kitti),
            "euroc" => Ok(Self::Euroc),
            other => Err(Error::InvalidArgument(format!(
                "unknown trajectory format `{other}` (tum, kitti, euroc)"
            ))),
        }
    }
}

/// A sequence of timestamped poses, stamps strictly increasing.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Timestamps in seconds, one per pose.
    pub stamps: Vec<f64>,
    /// Poses `T_world_cam`.
    pub poses: Vec<Se3>,
}

impl Trajectory {
    /// A trajectory from stamps and poses; checks equal lengths, finite
    /// values and strictly increasing stamps.
    pub fn new(stamps: Vec<f64>, poses: Vec<Se3>) -> Result<Self> {
        let here = Path::new("<trajectory>");
        if stamps.len() != poses.len() {
            return Err(Error::LengthMismatch {
                path: here.to_path_buf(),
                what: "one stamp per pose".into(),
                expected: poses.len(),
                found: stamps.len(),
            });
        }
        let mut mono = Monotonic::new();
        for (i, (t, p)) in stamps.iter().zip(&poses).enumerate() {
            if !t.is_finite() || !p.is_finite() {
                return Err(Error::NonFinite {
                    path: here.to_path_buf(),
                    line: i + 1,
                });
            }
            mono.check(here, i + 1, *t)?;
        }
        Ok(Self { stamps, poses })
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// True when there are no poses.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Camera positions (the translation parts).
    pub fn positions(&self) -> Vec<Vec3> {
        self.poses.iter().map(|p| p.translation).collect()
    }

    /// Cumulative path length at each pose (metres; 0 at the first).
    pub fn distances(&self) -> Vec<f64> {
        let mut d = Vec::with_capacity(self.len());
        let mut acc = 0.0;
        for (i, p) in self.poses.iter().enumerate() {
            if i > 0 {
                acc += (p.translation - self.poses[i - 1].translation).norm();
            }
            d.push(acc);
        }
        d
    }

    /// Total path length (metres).
    pub fn path_length(&self) -> f64 {
        self.distances().last().copied().unwrap_or(0.0)
    }

    /// The pose at time `t`, interpolated between the two neighbouring poses
    /// (slerp rotation, lerp translation); `None` outside the time span.
    pub fn pose_at(&self, t: f64) -> Option<Se3> {
        let first = *self.stamps.first()?;
        let last = *self.stamps.last()?;
        if !(t >= first && t <= last) {
            return None;
        }
        // first index with stamp >= t
        let hi = self.stamps.partition_point(|&s| s < t);
        if self.stamps.get(hi) == Some(&t) || hi == 0 {
            return self.poses.get(hi).copied();
        }
        let (t0, t1) = (self.stamps[hi - 1], self.stamps[hi]);
        let a = (t - t0) / (t1 - t0);
        Some(self.poses[hi - 1].interpolate_decoupled(&self.poses[hi], a))
    }

    /// Every pose right-multiplied by `extrinsic` (e.g. body poses times
    /// `T_BS` gives camera poses).
    pub fn right_multiplied(&self, extrinsic: &Se3) -> Self {
        Self {
            stamps: self.stamps.clone(),
            poses: self.poses.iter().map(|p| *p * *extrinsic).collect(),
        }
    }

    /// Read a file of the given format. For KITTI the stamps are the frame
    /// index; use [`Trajectory::read_kitti`] to give a `times.txt`.
    pub fn read(path: impl AsRef<Path>, format: TrajectoryFormat) -> Result<Self> {
        match format {
            TrajectoryFormat::Tum => Self::read_tum(path),
            TrajectoryFormat::Kitti => Self::read_kitti(path, None::<&Path>),
            TrajectoryFormat::Euroc => Self::read_euroc_csv(path),
        }
    }

    /// Read a TUM trajectory file.
    pub fn read_tum(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        Self::parse_tum(&read_to_string(path)?, path)
    }

    /// Parse TUM text; `path` only names the source in errors.
    pub fn parse_tum(text: &str, path: &Path) -> Result<Self> {
        let mut traj = Self::default();
        let mut mono = Monotonic::new();
        for (line, fields) in data_lines(text) {
            let v = parse_exact(path, line, &fields, 8)?;
            mono.check(path, line, v[0])?;
            let rotation = checked_quaternion(path, line, v[4], v[5], v[6], v[7])?;
            traj.stamps.push(v[0]);
            traj.poses
                .push(Se3::new(rotation, Vec3::new(v[1], v[2], v[3])));
        }
        Ok(traj)
    }

    /// The TUM text of this trajectory (full round-trip precision).
    pub fn to_tum_string(&self) -> String {
        let mut s = String::with_capacity(self.len() * 120);
        s.push_str("# timestamp tx ty tz qx qy qz qw\n");
        for (t, p) in self.stamps.iter().zip(&self.poses) {
            let a = p.to_array7();
            let _ = writeln!(
                s,
                "{t} {} {} {} {} {} {} {}",
                a[0], a[1], a[2], a[3], a[4], a[5], a[6]
            );
        }
        s
    }

    /// Write a TUM trajectory file.
    pub fn write_tum(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        crate::atomic_file::write_atomic(path, self.to_tum_string().as_bytes())
    }

    /// Read a KITTI pose file; stamps from `times` (one per line, same count)
    /// or, without it, the frame index `0, 1, 2, ...`.
    pub fn read_kitti(path: impl AsRef<Path>, times: Option<impl AsRef<Path>>) -> Result<Self> {
        let path = path.as_ref();
        let poses = Self::parse_kitti_poses(&read_to_string(path)?, path)?;
        let stamps = match times {
            Some(tp) => {
                let tp = tp.as_ref();
                let stamps = read_times(tp)?;
                if stamps.len() < poses.len() {
                    return Err(Error::LengthMismatch {
                        path: tp.to_path_buf(),
                        what: format!("one time per pose of {}", path.display()),
                        expected: poses.len(),
                        found: stamps.len(),
                    });
                }
                // times.txt may cover more frames than the (sliced) poses
                stamps[..poses.len()].to_vec()
            }
            None => (0..poses.len()).map(|i| i as f64).collect(),
        };
        Ok(Self { stamps, poses })
    }

    /// Parse KITTI pose lines; `path` only names the source in errors.
    pub fn parse_kitti_poses(text: &str, path: &Path) -> Result<Vec<Se3>> {
        data_lines(text)
            .map(|(line, fields)| {
                let v = parse_exact(path, line, &fields, 12)?;
                let mut m = [0.0; 12];
                m.copy_from_slice(&v);
                checked_matrix3x4(path, line, &m)
            })
            .collect()
    }

    /// The KITTI text of this trajectory (poses only; stamps are dropped).
    pub fn to_kitti_string(&self) -> String {
        let mut s = String::with_capacity(self.len() * 200);
        for p in &self.poses {
            let m = p.to_matrix3x4();
            let row: Vec<String> = m.iter().map(|v| v.to_string()).collect();
            s.push_str(&row.join(" "));
            s.push('\n');
        }
        s
    }

    /// Write a KITTI pose file (stamps are not part of the format: write a
    /// `times.txt` with [`write_times`] if they matter).
    pub fn write_kitti(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        crate::atomic_file::write_atomic(path, self.to_kitti_string().as_bytes())
    }

    /// Read a EuRoC ground-truth CSV (`t[ns], p xyz, q wxyz, ...`).
    pub fn read_euroc_csv(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        Self::parse_euroc_csv(&read_to_string(path)?, path)
    }

    /// Parse EuRoC ground-truth CSV text; `path` only names the source in errors.
    pub fn parse_euroc_csv(text: &str, path: &Path) -> Result<Self> {
        let mut traj = Self::default();
        let mut mono = Monotonic::new();
        for (line, fields) in data_lines(text) {
            if fields.len() < 8 {
                return Err(Error::ColumnCount {
                    path: path.to_path_buf(),
                    line,
                    expected: 8,
                    found: fields.len(),
                });
            }
            let t = parse_ns(path, line, fields[0])?;
            let v: Vec<f64> = fields[1..8]
                .iter()
                .map(|f| parse_f64(path, line, f))
                .collect::<Result<_>>()?;
            mono.check(path, line, t)?;
            let rotation = checked_quaternion(path, line, v[4], v[5], v[6], v[3])?;
            traj.stamps.push(t);
            traj.poses
                .push(Se3::new(rotation, Vec3::new(v[0], v[1], v[2])));
        }
        Ok(traj)
    }
}

/// Read a `times.txt`: one timestamp (seconds) a line, strictly increasing.
pub fn read_times(path: impl AsRef<Path>) -> Result<Vec<f64>> {
    let path = path.as_ref();
    parse_times(&read_to_string(path)?, path)
}

/// Parse `times.txt` text; `path` only names the source in errors.
pub fn parse_times(text: &str, path: &Path) -> Result<Vec<f64>> {
    let mut mono = Monotonic::new();
    data_lines(text)
        .map(|(line, fields)| {
            let v = parse_exact(path, line, &fields, 1)?;
            mono.check(path, line, v[0])?;
            Ok(v[0])
        })
        .collect()
}

/// Write a `times.txt` (one timestamp a line).
pub fn write_times(path: impl AsRef<Path>, stamps: &[f64]) -> Result<()> {
    let path = path.as_ref();
    let mut s = String::with_capacity(stamps.len() * 24);
    for t in stamps {
        let _ = writeln!(s, "{t}");
    }
    crate::atomic_file::write_atomic(path, s.as_bytes())
}

/// A rotation from a file's quaternion `(x, y, z, w)`, rejecting non-unit ones.
pub(crate) fn checked_quaternion(
    path: &Path,
    line: usize,
    x: f64,
    y: f64,
    z: f64,
    w: f64,
) -> Result<So3> {
    let norm = (x * x + y * y + z * z + w * w).sqrt();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(Error::NonUnitQuaternion {
            path: path.to_path_buf(),
            line,
            norm,
        });
    }
    So3::from_quaternion_xyzw(x, y, z, w).ok_or_else(|| Error::NonFinite {
        path: path.to_path_buf(),
        line,
    })
}

/// A pose from a row-major 3x4 matrix, rejecting non-rotations.
pub(crate) fn checked_matrix3x4(path: &Path, line: usize, m: &[f64; 12]) -> Result<Se3> {
    let r = vo_core::geometry::Mat3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    let off = (r.transpose() * r - vo_core::geometry::Mat3::identity())
        .abs()
        .max();
    if off > ROTATION_ORTHONORMALITY_TOLERANCE || r.determinant() <= 0.0 {
        return Err(Error::NotARotation {
            path: path.to_path_buf(),
            line,
        });
    }
    Se3::from_matrix3x4(m).ok_or_else(|| Error::NonFinite {
        path: path.to_path_buf(),
        line,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{shared_data, TempDir};

    fn sample() -> Trajectory {
        let poses = (0..20)
            .map(|i| {
                let a = i as f64 * 0.1;
                Se3::new(
                    So3::exp(&Vec3::new(0.1 * a, -0.2 * a, 0.3)),
                    Vec3::new(a, 2.0 * a, -a * a),
                )
            })
            .collect();
        Trajectory::new((0..20).map(|i| 100.0 + i as f64 * 0.05).collect(), poses).unwrap()
    }

    fn assert_close(a: &Trajectory, b: &Trajectory, tol: f64) {
        assert_eq!(a.len(), b.len());
        for (pa, pb) in a.poses.iter().zip(&b.poses) {
            assert!((pa.translation - pb.translation).norm() < tol);
            assert!((pa.rotation.inverse() * pb.rotation).angle() < tol);
        }
    }

    #[test]
    fn tum_round_trip_is_exact() {
        let dir = TempDir::new("traj_tum");
        let t = sample();
        let p = dir.path().join("a.txt");
        t.write_tum(&p).unwrap();
        let back = Trajectory::read_tum(&p).unwrap();
        assert_eq!(back.stamps, t.stamps);
        assert_close(&t, &back, 1e-12);
    }

    #[test]
    fn kitti_round_trip_with_times() {
        let dir = TempDir::new("traj_kitti");
        let t = sample();
        let p = dir.path().join("poses.txt");
        let tp = dir.path().join("times.txt");
        t.write_kitti(&p).unwrap();
        write_times(&tp, &t.stamps).unwrap();
        let back = Trajectory::read_kitti(&p, Some(&tp)).unwrap();
        assert_eq!(back.stamps, t.stamps);
        assert_close(&t, &back, 1e-12);
        let indexed = Trajectory::read(&p, TrajectoryFormat::Kitti).unwrap();
        assert_eq!(indexed.stamps[3], 3.0);
    }

    #[test]
    fn pose_at_interpolates_and_refuses_outside() {
        let t = sample();
        assert_eq!(t.pose_at(t.stamps[4]), Some(t.poses[4]));
        let mid = t.pose_at(0.5 * (t.stamps[4] + t.stamps[5])).unwrap();
        let expect = 0.5 * (t.poses[4].translation + t.poses[5].translation);
        assert!((mid.translation - expect).norm() < 1e-12);
        assert!(t.pose_at(99.0).is_none());
        assert!(t.pose_at(1e9).is_none());
        assert!(t.pose_at(f64::NAN).is_none());
    }

    fn tum_err(text: &str) -> Error {
        Trajectory::parse_tum(text, Path::new("x.txt")).unwrap_err()
    }

    #[test]
    fn tum_bad_input_gives_typed_errors_with_line() {
        let good = "0 0 0 0 0 0 0 1\n";
        match tum_err(&format!("# c\n{good}1 0 0 0 0 0 1\n")) {
            Error::ColumnCount {
                line: 3,
                expected: 8,
                found: 7,
                ..
            } => {}
            e => panic!("{e:?}"),
        }
        match tum_err(&format!("{good}1 0 0 zero 0 0 0 1\n")) {
            Error::Malformed { line: 2, .. } => {}
            e => panic!("{e:?}"),
        }
        match tum_err(&format!("{good}1 0 NaN 0 0 0 0 1\n")) {
            Error::NonFinite { line: 2, .. } => {}
            e => panic!("{e:?}"),
        }
        match tum_err(&format!("{good}1 0 0 0 0 0 0 1.1\n")) {
            Error::NonUnitQuaternion { line: 2, norm, .. } => assert!((norm - 1.1).abs() < 1e-12),
            e => panic!("{e:?}"),
        }
        match tum_err(&format!("{good}0 0 0 0 0 0 0 1\n")) {
            Error::NonMonotonicTimestamp { line: 2, .. } => {}
            e => panic!("{e:?}"),
        }
        let msg = tum_err(&format!("{good}1 0 0 0 0 0 0 2\n")).to_string();
        assert!(msg.starts_with("x.txt:2:"), "{msg}");
    }

    #[test]
    fn kitti_bad_input_gives_typed_errors() {
        let p = Path::new("k.txt");
        let r = Trajectory::parse_kitti_poses("1 0 0 0 0 1 0 0 0 0 1\n", p);
        assert!(matches!(r, Err(Error::ColumnCount { found: 11, .. })));
        let r = Trajectory::parse_kitti_poses("2 0 0 0 0 1 0 0 0 0 1 0\n", p);
        assert!(matches!(r, Err(Error::NotARotation { line: 1, .. })));
        let r = Trajectory::parse_kitti_poses("-1 0 0 0 0 1 0 0 0 0 1 0\n", p);
        assert!(matches!(r, Err(Error::NotARotation { .. })));
        let r = Trajectory::parse_kitti_poses("1 0 0 inf 0 1 0 0 0 0 1 0\n", p);
        assert!(matches!(r, Err(Error::NonFinite { .. })));
    }

    #[test]
    fn missing_files_are_io_errors_naming_the_file() {
        let e = Trajectory::read_tum("does/not/exist.txt").unwrap_err();
        assert!(matches!(e, Error::Io { .. }));
        assert!(e.to_string().contains("does/not/exist.txt"));
        let dir = TempDir::new("traj_short_times");
        let p = dir.path().join("p.txt");
        sample().write_kitti(&p).unwrap();
        let tp = dir.path().join("t.txt");
        write_times(&tp, &[0.0, 1.0]).unwrap();
        let e = Trajectory::read_kitti(&p, Some(&tp)).unwrap_err();
        assert!(matches!(e, Error::LengthMismatch { found: 2, .. }));
    }

    #[test]
    fn new_rejects_inconsistent_input() {
        assert!(Trajectory::new(vec![0.0], vec![]).is_err());
        assert!(Trajectory::new(vec![1.0, 1.0], vec![Se3::identity(); 2]).is_err());
        assert!(Trajectory::new(vec![f64::NAN], vec![Se3::identity()]).is_err());
    }

    #[test]
    fn reads_every_shared_trajectory() {
        let Some(data) = shared_data() else { return };
        let root = data.join("trajectories");
        let mut n = 0;
        for sub in ["euroc", "tum"] {
            for e in std::fs::read_dir(root.join(sub)).unwrap() {
                let t = Trajectory::read_tum(e.unwrap().path()).unwrap();
                assert!(t.len() > 100);
                n += 1;
            }
        }
        for e in std::fs::read_dir(root.join("kitti/poses")).unwrap() {
            let p = e.unwrap().path();
            let times = root.join("kitti/times").join(p.file_name().unwrap());
            let t = Trajectory::read_kitti(&p, Some(&times)).unwrap();
            assert!(t.path_length() > 100.0);
            n += 1;
        }
        assert!(n >= 24, "{n}");
        let gt = Trajectory::read_kitti(
            data.join("kitti/poses/07.txt"),
            Some(data.join("kitti/sequences/07/times.txt")),
        )
        .unwrap();
        assert_eq!(gt.len(), 160);
        let body = Trajectory::read_euroc_csv(
            data.join("euroc/V1_01_easy_first95/mav0/state_groundtruth_estimate0/data.csv"),
        )
        .unwrap();
        assert!(body.len() > 90);
    }
}
