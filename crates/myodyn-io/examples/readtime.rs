//! One table read over and over in one process, the first read and the best and median of all:
//! `cargo run --release -p myodyn-io --example readtime -- FILE [READS]` (docs/PERFORMANCE.md,
//! "Reading tables", compares two builds with it). A file whose name holds "gaps" is read with
//! gaps allowed. Run it as the `myodyn` command sets malloc: `MALLOC_ARENA_MAX=1`.
//!
//! `readtime --serve` reads one file per path given on a line of standard input and answers
//! each with the seconds the read took: `scripts/bench_tables.py interleave` alternates these
//! reads with pandas' and numpy's, so that all three are timed in the same minutes.
use myodyn_io::{read_table, ReadOptions};
use std::io::{BufRead, Write};
use std::path::Path;
use std::time::Instant;

/// The seconds one read of `path` takes.
fn time_read(path: &Path) -> Result<f64, String> {
    let options = ReadOptions {
        allow_gaps: path.to_string_lossy().contains("gaps"),
        ..Default::default()
    };
    let start = Instant::now();
    let table = read_table(path, &options).map_err(|e| e.to_string())?;
    let seconds = start.elapsed().as_secs_f64();
    drop(std::hint::black_box(table));
    Ok(seconds)
}

fn serve() {
    let mut out = std::io::stdout().lock();
    for line in std::io::stdin().lock().lines() {
        let Ok(line) = line else { break };
        let answer = match time_read(Path::new(line.trim_end())) {
            Ok(seconds) => format!("{seconds:.9}"),
            Err(e) => format!("error {e}"),
        };
        if writeln!(out, "{answer}").and_then(|_| out.flush()).is_err() {
            break;
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--serve") {
        return serve();
    }
    let Some(path) = args.get(1).map(std::path::PathBuf::from) else {
        eprintln!("usage: readtime FILE [READS] | readtime --serve");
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
    let mut seconds = Vec::with_capacity(reads);
    for _ in 0..reads {
        match time_read(&path) {
            Ok(s) => seconds.push(s),
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        }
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
