//! MiniLM latency per sentence (uncached) and per cached lookup. Needs the model
//! (scripts/fetch-models.sh); without it the benchmark says so and measures nothing.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use halo_tasks::config::TextEncoderConfig;
use halo_tasks::perception::{MiniLmEncoder, TextEncoder};

fn text_encoder(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let defaults = TextEncoderConfig::default();
    let config = TextEncoderConfig {
        model: root.join(&defaults.model),
        tokenizer: root.join(&defaults.tokenizer),
        cache_dir: std::env::temp_dir().join("halo-bench-embedding-cache"),
        ..defaults
    };
    let encoder = match MiniLmEncoder::load(&config) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("SKIPPED text encoder benchmark: {e}");
            return;
        }
    };
    let mut group = c.benchmark_group("minilm");
    group.sample_size(20);
    group.bench_function("short_sentence_uncached", |b| {
        b.iter(|| {
            encoder
                .embed_uncached(black_box("find a blue car"))
                .expect("embed")
        })
    });
    group.bench_function("caption_uncached", |b| {
        b.iter(|| {
            encoder
                .embed_uncached(black_box(
                    "a wooden house beside a lake surrounded by tall trees",
                ))
                .expect("embed")
        })
    });
    encoder.embed("find a blue car").expect("embed");
    group.bench_function("cached", |b| {
        b.iter(|| encoder.embed(black_box("find a blue car")).expect("embed"))
    });
    group.finish();
}

criterion_group!(benches, text_encoder);
criterion_main!(benches);
