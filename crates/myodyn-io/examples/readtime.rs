//! One table read over and over in one process, the first read and the best and median of all:
//! `cargo run --release -p myodyn-io --example readtime -- FILE [READS]` (docs/PERFORMANCE.md,
//! "Reading tables", compares two builds with it). A file whose name holds "gaps" is read with
//! gaps allowed. Run it as the `myodyn` command sets malloc: `MALLOC_ARENA_MAX=1`.
use myodyn_io::{read_table, ReadOptions};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1).map(std::path::PathBuf::from) else {
        eprintln!("usage: readtime FILE [READS]");
        std::process::exit(2);
    };
    let reads: usize = match args.get(2).map(|s| s.parse()) {
        None => 10,
        Some(Ok(reads)) if reads > 0 => reads,
        Some(_) => {
            eprintln!("READS must be a whole number above 0");
            std::process::exit(2);
        }
    };
    let options = ReadOptions {
        allow_gaps: path.to_string_lossy().contains("gaps"),
        ..Default::default()
    };
    let mut seconds = Vec::with_capacity(reads);
    for _ in 0..reads {
        let start = Instant::now();
        let table = match read_table(&path, &options) {
            Ok(table) => table,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        };
        seconds.push(start.elapsed().as_secs_f64());
        drop(std::hint::black_box(table));
    }
    let first = seconds[0];
    seconds.sort_by(f64::total_cmp);
    println!(
        "first {:.2} ms best {:.2} ms median {:.2} ms",
        first * 1e3,
        seconds[0] * 1e3,
        seconds[reads / 2] * 1e3
    );
}
