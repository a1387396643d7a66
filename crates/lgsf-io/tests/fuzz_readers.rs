//! Mutation fuzzing of every point-cloud reader: seeds of each format (PLY ascii and binary
//! in both byte orders, XYZ with and without normals, and the LAS, LAZ, E57 and PCD files of
//! other programs in `tests/data/formats`) are mutated, byte-wise and by structure (numbers
//! in headers made huge, zero or negative; type and format keywords swapped; ranges cut,
//! repeated, a range of the seed spliced in elsewhere), and each input is parsed in memory. Every input must
//! end in a cloud that passed validation or a clean error (malformed, degenerate or unknown
//! format, naming the file, one short line): no panic escapes, none takes more than
//! [`MAX_SECONDS`], none allocates more than [`MAX_PEAK_BYTES`] at once.
//!
//! `cargo test` runs [`DEFAULT_INPUTS`] inputs per seed. The long run (RELIABILITY.md):
//! `LGSF_FUZZ_INPUTS=100000 cargo test --release -p lgsf-io --test fuzz_readers -- --nocapture`,
//! which prints a table per seed. `LGSF_FUZZ_SEED` changes the mutation sequence and
//! `LGSF_FUZZ_SKIP` (names, comma-separated) leaves seeds out.

use lgsf_io::{detect_format, parse_point_cloud, write_point_cloud_ply, ErrorKind, Format, PlyEncoding, PointCloud, PropertyValues, VertexProperty};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Inputs per seed in a plain `cargo test`.
const DEFAULT_INPUTS: usize = 1500;
/// Slowest a single input may be (a debug build on a slow shared core included).
const MAX_SECONDS: f64 = 5.0;
/// Most memory one input may hold at once.
const MAX_PEAK_BYTES: usize = 256 << 20;

/// The system allocator, counting the bytes held and their peak.
struct Counting;

static HELD: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
/// The input being read (seed index and mutation number), for the report of a runaway one.
static CURRENT: AtomicUsize = AtomicUsize::new(usize::MAX);

/// Beyond this the allocator refuses (the process aborts, naming the input): an input that
/// asks for this much would take the machine down otherwise. Far above [`MAX_PEAK_BYTES`],
/// so that an input between the two is reported with the others.
const REFUSE_BEYOND: usize = 1 << 30;

/// Says which input asked for too much, without allocating.
fn report_runaway(size: usize) {
    use std::io::Write as _;
    let current = CURRENT.load(Ordering::Relaxed);
    let mut line = [0u8; 160];
    let mut cursor = std::io::Cursor::new(&mut line[..]);
    let _ = write!(cursor, "fuzz_readers: input {} of seed {} asked for {size} bytes\n", current % 1_000_000_000, current / 1_000_000_000);
    let n = cursor.position() as usize;
    let _ = std::io::stderr().write_all(&line[..n]);
}

// SAFETY: every call is forwarded to the system allocator unchanged; only counters are added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if HELD.load(Ordering::Relaxed) + layout.size() > REFUSE_BEYOND {
            report_runaway(layout.size());
            return std::ptr::null_mut();
        }
        // SAFETY: the caller's contract for `alloc` is passed on as is.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let held = HELD.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(held, Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as for `alloc`.
        unsafe { System.dealloc(ptr, layout) };
        HELD.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if HELD.load(Ordering::Relaxed) + new_size > REFUSE_BEYOND {
            report_runaway(new_size);
            return std::ptr::null_mut();
        }
        // SAFETY: as for `alloc`.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            // while the block moves, old and new are both held
            let both = HELD.fetch_add(new_size, Ordering::Relaxed) + new_size;
            PEAK.fetch_max(both, Ordering::Relaxed);
            HELD.fetch_sub(layout.size(), Ordering::Relaxed);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// A small deterministic generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Values that break size arithmetic.
const INTERESTING: [i128; 12] = [0, 1, -1, 2, 255, 65_535, 2_147_483_647, 2_147_483_648, 4_294_967_295, 4_294_967_296, 9_223_372_036_854_775_807, 18_446_744_073_709_551_615];

/// Keywords of the text headers, each swapped for another of its group.
const KEYWORDS: [&[&str]; 5] = [
    &["float", "double", "uchar", "int", "char", "short", "ushort", "uint", "float32", "int8"],
    &["ascii", "binary_little_endian", "binary_big_endian", "binary", "binary_compressed"],
    &["vertex", "face", "edge"],
    &["x", "y", "z", "nx", "rgb", "intensity"],
    &["SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "POINTS", "FIELDS"],
];

/// One mutation of `bytes` (with `other`, the unmutated seed, for splices).
fn mutate(rng: &mut Rng, bytes: &mut Vec<u8>, other: &[u8]) {
    if bytes.is_empty() {
        bytes.push(rng.next() as u8);
        return;
    }
    match rng.below(9) {
        0 => {
            for _ in 0..1 + rng.below(8) {
                let at = rng.below(bytes.len());
                bytes[at] = [0xff, 0, rng.next() as u8][rng.below(3)];
            }
        }
        1 => {
            let at = rng.below(bytes.len());
            let insert: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.next() as u8).collect();
            bytes.splice(at..at, insert);
        }
        2 => {
            let at = rng.below(bytes.len());
            let end = (at + 1 + rng.below(64)).min(bytes.len());
            bytes.drain(at..end);
        }
        3 => {
            let at = rng.below(bytes.len());
            let end = (at + 1 + rng.below(256)).min(bytes.len());
            let copy = bytes[at..end].to_vec();
            let to = rng.below(bytes.len());
            bytes.splice(to..to, copy);
        }
        4 => bytes.truncate(rng.below(bytes.len())),
        5 => {
            // a number in the header (the first 2 KB) becomes an interesting one
            let head = bytes.len().min(2048);
            let starts: Vec<usize> = (0..head).filter(|&i| bytes[i].is_ascii_digit() && (i == 0 || !bytes[i - 1].is_ascii_digit())).collect();
            if let Some(&start) = starts.get(rng.below(starts.len())) {
                let end = (start..bytes.len()).find(|&i| !bytes[i].is_ascii_digit()).unwrap_or(bytes.len());
                let value = INTERESTING[rng.below(INTERESTING.len())].to_string();
                bytes.splice(start..end, value.into_bytes());
            }
        }
        6 => {
            // a binary integer becomes an interesting one, little- or big-endian
            let width = [2usize, 4, 8][rng.below(3)];
            if bytes.len() > width {
                let at = rng.below(bytes.len() - width);
                let value = INTERESTING[rng.below(INTERESTING.len())] as u64;
                let le = value.to_le_bytes();
                let be = value.to_be_bytes();
                let source = if rng.below(2) == 0 { &le[..width] } else { &be[8 - width..] };
                bytes[at..at + width].copy_from_slice(source);
            }
        }
        7 => {
            let group = KEYWORDS[rng.below(KEYWORDS.len())];
            let from = group[rng.below(group.len())].as_bytes();
            let head = bytes.len().min(4096);
            if let Some(at) = bytes[..head].windows(from.len()).position(|w| w == from) {
                let to = group[rng.below(group.len())].as_bytes().to_vec();
                bytes.splice(at..at + from.len(), to);
            }
        }
        _ => {
            let at = rng.below(bytes.len());
            let from = rng.below(other.len().max(1));
            let end = (from + 1 + rng.below(512)).min(other.len());
            bytes.splice(at.., other.get(from..end).unwrap_or_default().iter().copied());
        }
    }
}

/// A cloud for the PLY and XYZ seeds: a noisy patch with normals and two extra properties.
fn seed_cloud() -> PointCloud {
    let n = 60;
    let positions: Vec<[f64; 3]> = (0..n).map(|i| {
        let (u, v) = (f64::from(i % 8) / 7.0, f64::from(i / 8) / 7.0);
        [u, v, 0.1 * (u * 3.0).sin() * v]
    }).collect();
    PointCloud {
        positions,
        normals: Some(vec![[0.0, 0.0, 1.0]; n as usize]),
        extra: vec![
            VertexProperty { name: "red".into(), values: PropertyValues::U8((0..n).map(|i| i as u8).collect()) },
            VertexProperty { name: "intensity".into(), values: PropertyValues::F32((0..n).map(|i| i as f32 * 0.5).collect()) },
        ],
        ..PointCloud::default()
    }
}

/// The seeds: (file name, bytes).
fn seeds() -> Vec<(String, Vec<u8>)> {
    let cloud = seed_cloud();
    let ply = |encoding| {
        let mut out = Vec::new();
        write_point_cloud_ply(&mut out, &cloud, encoding).unwrap();
        out
    };
    let xyz: String = cloud.positions.iter().map(|p| format!("{} {} {}\n", p[0], p[1], p[2])).collect();
    let xyzn: String = std::iter::once("# x y z nx ny nz\n".to_owned())
        .chain(cloud.positions.iter().map(|p| format!("{:.6},{:.6},{:.6},0,0,1\n", p[0], p[1], p[2])))
        .collect();
    let mut seeds = vec![
        ("ascii.ply".to_owned(), ply(PlyEncoding::Ascii)),
        ("binary_le.ply".to_owned(), ply(PlyEncoding::BinaryLittleEndian)),
        ("binary_be.ply".to_owned(), ply(PlyEncoding::BinaryBigEndian)),
        ("cloud.xyz".to_owned(), xyz.into_bytes()),
        ("cloud.xyzn".to_owned(), xyzn.into_bytes()),
    ];
    let fixtures = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/formats");
    for file in ["georef.las", "georef.laz", "two_scans.e57", "open3d_ascii.pcd", "open3d_binary.pcd", "open3d_compressed.pcd", "organized.pcd"] {
        seeds.push((file.to_owned(), std::fs::read(fixtures.join(file)).unwrap()));
    }
    seeds
}

/// What fuzzing one seed found.
#[derive(Default)]
struct Tally {
    inputs: usize,
    accepted: usize,
    rejected: usize,
    slowest: Duration,
    peak: usize,
    problems: Vec<String>,
}

fn check_one(name: &str, bytes: &[u8], tally: &mut Tally) {
    let baseline = HELD.load(Ordering::Relaxed);
    PEAK.store(baseline, Ordering::Relaxed);
    let started = Instant::now();
    let outcome = std::panic::catch_unwind(|| {
        let format = detect_format(name, &bytes[..bytes.len().min(4096)]).unwrap_or(Format::Xyz);
        parse_point_cloud(bytes, format, name)
    });
    let took = started.elapsed();
    let peak = PEAK.load(Ordering::Relaxed).saturating_sub(baseline);
    tally.inputs += 1;
    tally.slowest = tally.slowest.max(took);
    tally.peak = tally.peak.max(peak);
    let mut problem = |what: String| {
        if tally.problems.len() < 5 {
            tally.problems.push(what);
        }
    };
    if took.as_secs_f64() > MAX_SECONDS {
        problem(format!("took {took:?} ({} bytes)", bytes.len()));
    }
    if peak > MAX_PEAK_BYTES {
        problem(format!("held {peak} bytes at once ({} bytes of input)", bytes.len()));
    }
    match outcome {
        Err(_) => problem(format!("panicked on {} bytes: {:?}", bytes.len(), &bytes[..bytes.len().min(64)])),
        Ok(Ok(cloud)) => {
            tally.accepted += 1;
            if cloud.positions.iter().flatten().any(|v| !v.is_finite()) {
                problem("accepted a cloud with a non-finite coordinate".into());
            }
        }
        Ok(Err(e)) => {
            tally.rejected += 1;
            let message = e.to_string();
            let clean = matches!(e.kind(), ErrorKind::Malformed | ErrorKind::Degenerate | ErrorKind::UnknownFormat)
                && message.starts_with(&format!("{name}: "))
                && message.len() < 600
                && !message.contains('\n');
            // only the LAZ decoder's own assertions are caught inside the reader (see
            // scanner_formats.rs); any other decoder giving up is a bug of ours
            let decoder_gave_up = message.contains("decoder gave up") && !name.ends_with(".laz");
            if !clean || decoder_gave_up {
                problem(format!("unclear rejection ({:?}): {message}", e.kind()));
            }
        }
    }
}

/// The mutated inputs of one seed, in order; the same sequence for the same `LGSF_FUZZ_SEED`,
/// seed name and bytes, whatever else runs.
struct Inputs<'a> {
    rng: Rng,
    original: &'a [u8],
}

impl<'a> Inputs<'a> {
    fn of(seed: u64, name: &str, original: &'a [u8]) -> Self {
        let by_name = name.bytes().fold(0xCBF2_9CE4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01B3));
        Self { rng: Rng(seed ^ by_name), original }
    }
}

impl Iterator for Inputs<'_> {
    type Item = Vec<u8>;

    fn next(&mut self) -> Option<Vec<u8>> {
        let mut bytes = self.original.to_vec();
        for _ in 0..1 + self.rng.below(3) {
            mutate(&mut self.rng, &mut bytes, self.original);
        }
        Some(bytes)
    }
}

/// The default `LGSF_FUZZ_SEED`.
const DEFAULT_SEED: u64 = 0x9E37_79B9_7F4A_7C15;

/// Inputs the long runs found (seed name, input number under [`DEFAULT_SEED`]), replayed by
/// every run: a LAZ file whose batch buffer was 4 GiB (record length 65,535).
const FOUND: [(&str, usize); 1] = [("georef.laz", 37_482)];

#[test]
fn every_reader_survives_mutated_input_with_a_clean_answer_in_bounded_time_and_memory() {
    let per_seed: usize = std::env::var("LGSF_FUZZ_INPUTS").ok().and_then(|v| v.parse().ok()).unwrap_or(DEFAULT_INPUTS);
    let seed: u64 = std::env::var("LGSF_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(DEFAULT_SEED);
    // LGSF_FUZZ_SKIP: seeds to leave out, by name (comma-separated)
    let skip = std::env::var("LGSF_FUZZ_SKIP").unwrap_or_default();
    let all = seeds();
    let seeds: Vec<_> = all.iter().filter(|(name, _)| !skip.split(',').any(|s| s.trim() == name)).collect();
    // panics are counted by catch_unwind; the default hook would print each one
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut report = vec![format!("{:<22} {:>8} {:>9} {:>9} {:>11} {:>10}", "seed", "inputs", "accepted", "rejected", "slowest ms", "peak MiB")];
    let mut problems = Vec::new();
    for (name, number) in FOUND {
        let original = &all.iter().find(|(n, _)| n == name).expect("a seed of that name").1;
        let input = Inputs::of(DEFAULT_SEED, name, original).nth(number).unwrap();
        // still the input that was found (a change to the mutations would replay another):
        // its LAS header's point record length is 65,535
        assert_eq!(input.get(105..107), Some(&[0xff, 0xff][..]), "FOUND no longer names the input it was found as");
        CURRENT.store(number, Ordering::Relaxed);
        let mut tally = Tally::default();
        check_one(name, &input, &mut tally);
        problems.extend(tally.problems.into_iter().map(|p| format!("{name} input {number} (found before): {p}")));
    }
    for (index, (name, original)) in seeds.iter().enumerate() {
        let mut tally = Tally::default();
        eprintln!("fuzz_readers: {name}");
        for (iteration, bytes) in Inputs::of(seed, name, original).take(per_seed).enumerate() {
            CURRENT.store(index * 1_000_000_000 + iteration, Ordering::Relaxed);
            if iteration > 0 && iteration % 10_000 == 0 {
                // where a crash no hook can report (a stack overflow) happened, to within 10,000
                eprintln!("fuzz_readers: {name}: {iteration} inputs");
            }
            check_one(name, &bytes, &mut tally);
        }
        report.push(format!(
            "{name:<22} {:>8} {:>9} {:>9} {:>11.1} {:>10.1}",
            tally.inputs,
            tally.accepted,
            tally.rejected,
            tally.slowest.as_secs_f64() * 1e3,
            tally.peak as f64 / f64::from(1 << 20)
        ));
        problems.extend(tally.problems.into_iter().map(|p| format!("{name}: {p}")));
    }
    std::panic::set_hook(hook);
    println!("{}", report.join("\n"));
    assert!(problems.is_empty(), "fuzzing found:\n{}", problems.join("\n"));
}
