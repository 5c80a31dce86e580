//! Rendering speed of synthetic frames: one 640x480 frame (rasterise,
//! photometrics, noise) on one core, per world family.
//!
//! `cargo bench -p host-train --no-default-features --bench render`

use criterion::{criterion_group, criterion_main, Criterion};
use host_train::synth::{FrameBuffer, SynthSequence, SynthSpec, WorldFamily};

fn render(c: &mut Criterion) {
    let mut group = c.benchmark_group("render_640x480");
    group.sample_size(30);
    for world in WorldFamily::ALL {
        let seq =
            SynthSequence::new(SynthSpec::new(world, 7).with_frames(200)).expect("spec is valid");
        let mut frame = FrameBuffer::default();
        // bake the textures this world uses before timing
        for i in 0..seq.len() {
            seq.render(i, &mut frame).expect("frame in range");
        }
        let mut i = 0;
        group.bench_function(world.name(), |b| {
            b.iter(|| {
                seq.render(i % seq.len(), &mut frame)
                    .expect("frame in range");
                i += 7;
            })
        });
    }
    group.finish();
    let mut group = c.benchmark_group("build_sequence");
    group.sample_size(20);
    for world in WorldFamily::ALL {
        group.bench_function(world.name(), |b| {
            let mut seed = 0;
            b.iter(|| {
                seed += 1;
                SynthSequence::new(SynthSpec::new(world, seed).with_frames(250))
                    .expect("spec is valid")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, render);
criterion_main!(benches);
