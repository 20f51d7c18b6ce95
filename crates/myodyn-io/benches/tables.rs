//! Reading text tables and C3D analogs, for `scripts/bench_tables.sh` (the peers — pandas,
//! numpy.loadtxt, ezc3d — are timed on the same files in the same run by
//! scripts/bench_tables.py). Files: $MYODYN_BENCH_DIR/emg_60s.sto, .csv, _numpy.csv,
//! _pandas.csv, _spaces.sto and _gaps.sto, the acquisition systems' exports _emgworks.csv,
//! _discover.csv (Delsys) and _nexus.csv (Vicon), and data/c3d/mega.c3d.
use criterion::{criterion_group, criterion_main, Criterion};
use myodyn_io::{read_c3d_analogs, read_table, ReadOptions};
use std::path::PathBuf;

fn tables(c: &mut Criterion) {
    // malloc set as the `myodyn` command sets it (src/main.rs, `settle_allocator`): one arena
    // for all threads. Without it the reading threads' arenas hand their freed columns back to
    // the system after each read, and every read pays for fresh pages again.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes malloc's settings; called before the reads start threads.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, 1);
    }
    let dir = PathBuf::from(
        std::env::var("MYODYN_BENCH_DIR").unwrap_or_else(|_| "/tmp/myodyn_bench_tables".into()),
    );
    let mut group = c.benchmark_group("read");
    group.sample_size(10);
    for name in [
        "emg_60s.sto",
        "emg_60s.csv",
        "emg_60s_numpy.csv",
        "emg_60s_pandas.csv",
        "emg_60s_spaces.sto",
        "emg_60s_gaps.sto",
        "emg_60s_emgworks.csv",
        "emg_60s_discover.csv",
        "emg_60s_nexus.csv",
    ] {
        let path = dir.join(name);
        if !path.exists() {
            eprintln!("{} missing: run scripts/bench_tables.sh", path.display());
            continue;
        }
        // The table with a channel of NaN is read as a run with allow_gaps reads it.
        let options = ReadOptions {
            allow_gaps: name.contains("gaps"),
            ..Default::default()
        };
        group.bench_function(name, |b| b.iter(|| read_table(&path, &options).unwrap()));
    }
    // A real OpenSim output: inverse dynamics of walk36 (6097 rows x 24 columns, padded cells).
    let id =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/gait_lowerlimb/walk36/id.sto");
    group.bench_function("walk36_id.sto", |b| {
        b.iter(|| read_table(&id, &ReadOptions::default()).unwrap())
    });
    // The cells of the EMG table split beforehand (no row scanning, no file reading, no
    // columns), each parsed alone: by the standard library and by fast-float2 (Lemire's
    // fast_float, the fastest published correctly rounded parser), for what parsing the numbers
    // alone costs per cell on this machine.
    if let Ok(text) = std::fs::read(dir.join("emg_60s.sto")) {
        let body = text
            .split(|b| *b == b'\n')
            .skip_while(|line| !line.starts_with(b"endheader"))
            .skip(2);
        let cells: Vec<&[u8]> = body
            .flat_map(|line| line.split(|b| *b == b'\t'))
            .filter(|cell| !cell.is_empty())
            .collect();
        eprintln!("{} cells", cells.len());
        group.bench_function("cells_std_parse", |b| {
            b.iter(|| {
                cells
                    .iter()
                    .map(|c| std::str::from_utf8(c).unwrap().parse::<f64>().unwrap())
                    .sum::<f64>()
            })
        });
        group.bench_function("cells_fast_float2", |b| {
            b.iter(|| {
                cells
                    .iter()
                    .map(|c| fast_float2::parse::<f64, _>(c).unwrap())
                    .sum::<f64>()
            })
        });
    }
    let c3d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/c3d/mega.c3d");
    group.bench_function("mega.c3d", |b| b.iter(|| read_c3d_analogs(&c3d).unwrap()));
    group.finish();
}

criterion_group!(benches, tables);
criterion_main!(benches);
