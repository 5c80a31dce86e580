//! Forward-pass timings at 180 keypoints on one core: unfolded f32
//! reference, folded f32, int8; plus blob decoding and folding.
//!
//! Run: `cargo bench -p agent-core --bench inference`. Times are the
//! benchmark thread's CPU time (`CLOCK_THREAD_CPUTIME_ID` via `cpu-time`),
//! not wall time: the shared development host runs many jobs on 2 cores, and
//! wall time there measures the scheduler. Set `AGENT_BENCH_WALL=1` for
//! wall-clock time on an idle machine.

use std::time::Duration;

use agent_core::blob::F32_BLOB_MAX_LEN;
use agent_core::int8::INT8_BLOB_MAX_LEN;
use agent_core::observation::Observation;
use agent_core::synthetic::{random_model, random_observation, tracking_observation};
use agent_core::*;
use cpu_time::ThreadTime;
use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{black_box, Criterion};

/// CPU time of the calling thread.
struct ThreadCpu(WallTime);

impl Measurement for ThreadCpu {
    type Intermediate = ThreadTime;
    type Value = Duration;

    fn start(&self) -> ThreadTime {
        ThreadTime::now()
    }
    fn end(&self, i: ThreadTime) -> Duration {
        i.elapsed()
    }
    fn add(&self, v1: &Duration, v2: &Duration) -> Duration {
        *v1 + *v2
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, v: &Duration) -> f64 {
        v.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        self.0.formatter()
    }
}

fn bench<M: Measurement + 'static>(c: &mut Criterion<M>) {
    let mut m = Box::new(ModelF32::zeroed());
    random_model(7, &mut m);
    let mut folded = Box::new(FoldedF32::zeroed());
    folded.fold_from(&m);
    let mut scratch = Box::new(Scratch::<180>::new());
    let mut rng = Pcg32::with_stream(7, 1);
    let calib: Vec<Observation> = (0..2000).map(|_| random_observation(&mut rng)).collect();
    let cal = calibrate(&folded, &calib, &mut scratch).expect("calibrate");
    let mut int8 = Box::new(ModelInt8::zeroed());
    quantize_int8(&folded, &m.header, &cal, None, &mut int8).expect("quantise");
    let obs: Observation = tracking_observation(&mut rng, 180);
    let obs0: Observation = tracking_observation(&mut rng, 0);

    c.bench_function("f32_reference_180kp", |b| {
        b.iter(|| forward_f32_logits(&m, black_box(&obs)))
    });
    c.bench_function("f32_folded_180kp", |b| {
        b.iter(|| folded.logits(black_box(&obs), &mut scratch))
    });
    c.bench_function("f32_folded_0kp", |b| {
        b.iter(|| folded.logits(black_box(&obs0), &mut scratch))
    });
    c.bench_function("int8_180kp", |b| {
        b.iter(|| int8.logits(black_box(&obs), &mut scratch))
    });
    c.bench_function("int8_0kp", |b| {
        b.iter(|| int8.logits(black_box(&obs0), &mut scratch))
    });

    let mut fblob = vec![0u8; F32_BLOB_MAX_LEN];
    let fl = encode_f32(&m.params(), &m.header, &mut fblob).expect("encode");
    let mut iblob = vec![0u8; INT8_BLOB_MAX_LEN];
    let il = encode_int8(&int8, &mut iblob).expect("encode");
    let mut back = Box::new(ModelInt8::zeroed());
    c.bench_function("decode_int8_blob", |b| {
        b.iter(|| decode_int8(black_box(&iblob[..il]), &mut back))
    });
    let mut fback = Box::new(ModelF32::zeroed());
    c.bench_function("decode_f32_blob", |b| {
        b.iter(|| decode_f32(black_box(&fblob[..fl]), &mut fback))
    });
    c.bench_function("fold_f32", |b| b.iter(|| folded.fold_from(black_box(&m))));
}

fn main() {
    if std::env::var_os("AGENT_BENCH_WALL").is_some() {
        let mut c = Criterion::default().configure_from_args();
        bench(&mut c);
        c.final_summary();
    } else {
        let mut c = Criterion::default()
            .with_measurement(ThreadCpu(WallTime))
            .configure_from_args();
        bench(&mut c);
        c.final_summary();
    }
}
