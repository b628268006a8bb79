//! `report::render` on a small synthetic run folder: every plot that applies
//! is written, is a valid PNG of the documented size, and is not blank.
//!
//! The PNGs are decoded here (a minimal inflate and PNG unfilter, enough for
//! the 8-bit RGB files plotters writes) so the check reads the pixels that
//! are in the file, not a buffer that may differ from it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use flockmesh_agent::law::Terms;
use flockmesh_simbridge::metrics::compute;
use flockmesh_simbridge::report::{
    self, DISTANCES_PNG, GOAL_ERROR_PNG, OBSTACLES_PNG, ORIENTATION_PNG, PATHS_PNG, PATHS_SIZE,
    SAFETY_PNG, SERIES_SIZE, UGV_CLUSTER_PNG,
};
use flockmesh_simbridge::run_folder::write_run;
use flockmesh_simbridge::runner::{AgentInfo, AgentRecord, ClusterRecord, Run, TickRecord};
use flockmesh_simbridge::scenario::{Scenario, Vec3};

/// The synthetic fleet: three UAVs (and, with extras, one UGV, a static
/// sphere, a sphere that jumps once at 5 s, a wall, a goal that moves at 6 s
/// and an orientation reference).
fn synthetic_scenario(with_extras: bool) -> Scenario {
    let uavs = r#"
[scenario]
name = "synthetic"
dt_s = 0.05
duration_s = 9.95

[[agents]]
id = "uav1"
kind = "uav"
q = [0.0, 0.0, 1.0]
[[agents]]
id = "uav2"
kind = "uav"
q = [0.5, 0.0, 1.0]
[[agents]]
id = "uav3"
kind = "uav"
q = [0.25, 0.433, 1.0]
"#;
    let extras = r#"
[[agents]]
id = "ugv1"
kind = "ugv"
q = [-0.5, 0.0, 0.0]

[ugv]
d_ugv = 0.5
angle_deg = 180.0

[goal]
q = [1.5, 0.0, 1.0]
[[goal.waypoints]]
t_s = 6.0
q = [2.0, 0.0, 1.0]

[orientation]
reference_deg = 0.0
agent = "uav1"

[[obstacles]]
id = "o1"
kind = "sphere"
centre = [0.8, 0.9, 1.0]
radius = 0.25
[[obstacles]]
id = "o2"
kind = "sphere"
centre = [0.5, -0.8, 1.0]
radius = 0.15
interpolate = false
[[obstacles.waypoints]]
t_s = 5.0
centre = [1.2, 0.7, 1.0]
[[obstacles]]
id = "w1"
kind = "wall"
point = [0.0, -1.2, 1.0]
normal = [0.0, 1.0, 0.0]
"#;
    let shape = r#"
[formation]
kind = "shape"
[formation.points]
uav1 = [0.0, 0.0, 0.0]
uav2 = [0.5, 0.0, 0.0]
uav3 = [0.25, 0.433, 0.0]
"#;
    let text = if with_extras {
        format!("{uavs}{extras}")
    } else {
        format!("{uavs}{shape}")
    };
    Scenario::from_toml_str(&text, "synthetic.toml").expect("the synthetic scenario is valid")
}

fn record(q: Vec3, p: Vec3, neighbours: &[&str], correction: f64) -> AgentRecord {
    AgentRecord {
        q,
        p,
        mq: q,
        mp: p,
        terms: Terms::default(),
        u: Vec3::zeros(),
        world_velocity: p,
        neighbours: neighbours.iter().map(|n| Arc::from(*n)).collect(),
        safe: Vec3::new(correction, 0.0, 0.0),
        infeasible: false,
    }
}

/// Writes a run folder with the product's writer: three UAVs closing into a
/// triangle while the formation turns and drifts towards the goal, and with
/// extras a UGV trailing their centroid; `correction` is the safety
/// filter's (m/s, along x) at every tick.
fn synthetic_run(dir: &Path, with_extras: bool, correction: f64) {
    let scenario = synthetic_scenario(with_extras);
    let ids = ["uav1", "uav2", "uav3"];
    let ticks = (0..scenario.ticks())
        .map(|k| {
            let t = scenario.time_of(k);
            let shrink = 1.0 + (-t / 3.0).exp();
            let turn = 1.5 * (-t / 4.0).exp();
            let drift = 0.1 * t;
            let mut agents = Vec::new();
            let mut centroid = Vec3::zeros();
            for (n, id) in ids.iter().enumerate() {
                let a = turn + n as f64 * 2.0 * std::f64::consts::PI / 3.0;
                let r = 0.2887 * shrink;
                let q = Vec3::new(drift + r * a.cos(), r * a.sin(), 1.0);
                centroid += q / 3.0;
                let others: Vec<&str> = ids.into_iter().filter(|o| o != id).collect();
                agents.push(record(q, Vec3::new(0.1, 0.0, 0.0), &others, correction));
            }
            let mut clusters = Vec::new();
            if with_extras {
                let q = Vec3::new(
                    centroid.x - 0.5 - 0.3 * (-t).exp(),
                    centroid.y + 0.05 * (t * 3.0).sin(),
                    0.0,
                );
                agents.push(record(
                    q,
                    Vec3::new(0.1, 0.0, 0.0),
                    &["cluster-ugv1"],
                    correction,
                ));
                clusters.push(ClusterRecord {
                    ugv: 3,
                    centre: Some(centroid),
                    members: vec![0, 1, 2],
                });
            }
            TickRecord {
                tick: k,
                t,
                agents,
                goal: scenario.goal().map(|g| g.at_tick(k).1),
                obstacles: scenario
                    .obstacles()
                    .iter()
                    .map(|o| o.geometry_at(k, t))
                    .collect(),
                clusters,
                cluster_update: None,
            }
        })
        .collect();
    let run = Run {
        agents: scenario
            .agents()
            .iter()
            .map(|a| AgentInfo {
                id: a.id.clone(),
                kind: a.kind,
            })
            .collect(),
        dt_s: scenario.dt_s(),
        ticks,
        events: Vec::new(),
    };
    let metrics = compute(&scenario, &run);
    write_run(dir, &scenario, &run, &metrics).expect("the run folder is written");
}

// ---------------------------------------------------------------------------
// Minimal PNG reader (zlib inflate, RFC 1950/1951; PNG filters, RFC 2083)
// ---------------------------------------------------------------------------

struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
    bit: u32,
    nbits: u32,
}

impl Bits<'_> {
    fn need(&mut self, n: u32) -> u32 {
        while self.nbits < n {
            let byte = *self.data.get(self.pos).expect("deflate stream ended early");
            self.pos += 1;
            self.bit |= u32::from(byte) << self.nbits;
            self.nbits += 8;
        }
        let v = self.bit & ((1u32 << n) - 1);
        self.bit >>= n;
        self.nbits -= n;
        v
    }
}

/// Canonical Huffman decoding table: counts per length, symbols by code.
struct Huffman {
    counts: [u16; 16],
    symbols: Vec<u16>,
}

impl Huffman {
    fn new(lengths: &[u8]) -> Self {
        let mut counts = [0u16; 16];
        for &l in lengths {
            counts[l as usize] += 1;
        }
        counts[0] = 0;
        let mut offs = [0u16; 16];
        for l in 1..16 {
            offs[l] = offs[l - 1] + counts[l - 1];
        }
        let mut symbols = vec![0u16; lengths.len()];
        for (s, &l) in lengths.iter().enumerate() {
            if l != 0 {
                symbols[offs[l as usize] as usize] = s as u16;
                offs[l as usize] += 1;
            }
        }
        Huffman { counts, symbols }
    }

    fn decode(&self, b: &mut Bits) -> u16 {
        let (mut code, mut first, mut index) = (0i32, 0i32, 0i32);
        for len in 1..16 {
            code |= b.need(1) as i32;
            let count = i32::from(self.counts[len]);
            if code - count < first {
                return self.symbols[(index + (code - first)) as usize];
            }
            index += count;
            first += count;
            first <<= 1;
            code <<= 1;
        }
        panic!("invalid Huffman code");
    }
}

const LEN_BASE: [u16; 29] = [
    3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131,
    163, 195, 227, 258,
];
const LEN_EXTRA: [u32; 29] = [
    0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0,
];
const DIST_BASE: [u16; 30] = [
    1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537,
    2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577,
];
const DIST_EXTRA: [u32; 30] = [
    0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13,
    13,
];

fn inflate_block(b: &mut Bits, out: &mut Vec<u8>, lit: &Huffman, dist: &Huffman) {
    loop {
        let sym = lit.decode(b);
        match sym {
            0..=255 => out.push(sym as u8),
            256 => return,
            _ => {
                let i = usize::from(sym - 257);
                let len = usize::from(LEN_BASE[i]) + b.need(LEN_EXTRA[i]) as usize;
                let d = usize::from(dist.decode(b));
                let back = usize::from(DIST_BASE[d]) + b.need(DIST_EXTRA[d]) as usize;
                assert!(back <= out.len(), "distance beyond the output");
                let start = out.len() - back;
                for k in 0..len {
                    out.push(out[start + k]);
                }
            }
        }
    }
}

fn zlib_decompress(data: &[u8]) -> Vec<u8> {
    assert!(
        data.len() > 2 && data[0] & 0x0f == 8,
        "not a zlib deflate stream"
    );
    let mut b = Bits {
        data: &data[2..],
        pos: 0,
        bit: 0,
        nbits: 0,
    };
    let mut out = Vec::new();
    loop {
        let last = b.need(1) == 1;
        match b.need(2) {
            0 => {
                b.bit = 0;
                b.nbits = 0;
                let len = usize::from(u16::from_le_bytes([b.data[b.pos], b.data[b.pos + 1]]));
                b.pos += 4;
                out.extend_from_slice(&b.data[b.pos..b.pos + len]);
                b.pos += len;
            }
            1 => {
                let mut l = [0u8; 288];
                l[..144].fill(8);
                l[144..256].fill(9);
                l[256..280].fill(7);
                l[280..].fill(8);
                inflate_block(
                    &mut b,
                    &mut out,
                    &Huffman::new(&l),
                    &Huffman::new(&[5u8; 30]),
                );
            }
            2 => {
                let hlit = b.need(5) as usize + 257;
                let hdist = b.need(5) as usize + 1;
                let hclen = b.need(4) as usize + 4;
                const ORDER: [usize; 19] = [
                    16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15,
                ];
                let mut cl = [0u8; 19];
                for &o in ORDER.iter().take(hclen) {
                    cl[o] = b.need(3) as u8;
                }
                let clh = Huffman::new(&cl);
                let mut lengths = Vec::with_capacity(hlit + hdist);
                while lengths.len() < hlit + hdist {
                    match clh.decode(&mut b) {
                        s @ 0..=15 => lengths.push(s as u8),
                        16 => {
                            let prev = *lengths.last().expect("repeat with no previous length");
                            for _ in 0..3 + b.need(2) {
                                lengths.push(prev);
                            }
                        }
                        17 => lengths.extend(std::iter::repeat_n(0, 3 + b.need(3) as usize)),
                        _ => lengths.extend(std::iter::repeat_n(0, 11 + b.need(7) as usize)),
                    }
                }
                let lit = Huffman::new(&lengths[..hlit]);
                let dist = Huffman::new(&lengths[hlit..]);
                inflate_block(&mut b, &mut out, &lit, &dist);
            }
            _ => panic!("invalid deflate block type"),
        }
        if last {
            return out;
        }
    }
}

struct Image {
    width: u32,
    height: u32,
    /// RGB, row-major.
    pixels: Vec<u8>,
}

fn read_png(path: &Path) -> Image {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{}: not a PNG",
        path.display()
    );
    let (mut pos, mut width, mut height, mut channels) = (8, 0u32, 0u32, 0usize);
    let mut idat = Vec::new();
    let mut saw_end = false;
    while pos + 8 <= bytes.len() {
        let len = u32::from_be_bytes(bytes[pos..pos + 4].try_into().unwrap()) as usize;
        let kind = &bytes[pos + 4..pos + 8];
        let body = &bytes[pos + 8..pos + 8 + len];
        match kind {
            b"IHDR" => {
                width = u32::from_be_bytes(body[0..4].try_into().unwrap());
                height = u32::from_be_bytes(body[4..8].try_into().unwrap());
                assert_eq!(body[8], 8, "bit depth");
                channels = match body[9] {
                    2 => 3,
                    6 => 4,
                    other => panic!("colour type {other}"),
                };
                assert_eq!(body[12], 0, "interlacing is not expected");
            }
            b"IDAT" => idat.extend_from_slice(body),
            b"IEND" => saw_end = true,
            _ => {}
        }
        pos += 12 + len;
    }
    assert!(saw_end, "{}: no IEND chunk", path.display());
    let raw = zlib_decompress(&idat);
    let stride = width as usize * channels;
    assert_eq!(raw.len(), height as usize * (stride + 1), "decoded size");
    let mut img = vec![0u8; height as usize * stride];
    for y in 0..height as usize {
        let filter = raw[y * (stride + 1)];
        let line = &raw[y * (stride + 1) + 1..(y + 1) * (stride + 1)];
        for x in 0..stride {
            let a = if x >= channels {
                img[y * stride + x - channels]
            } else {
                0
            };
            let b = if y > 0 { img[(y - 1) * stride + x] } else { 0 };
            let c = if x >= channels && y > 0 {
                img[(y - 1) * stride + x - channels]
            } else {
                0
            };
            let v = match filter {
                0 => line[x],
                1 => line[x].wrapping_add(a),
                2 => line[x].wrapping_add(b),
                3 => line[x].wrapping_add(((u16::from(a) + u16::from(b)) / 2) as u8),
                4 => {
                    let p = i16::from(a) + i16::from(b) - i16::from(c);
                    let (pa, pb, pc) = (
                        (p - i16::from(a)).abs(),
                        (p - i16::from(b)).abs(),
                        (p - i16::from(c)).abs(),
                    );
                    let pred = if pa <= pb && pa <= pc {
                        a
                    } else if pb <= pc {
                        b
                    } else {
                        c
                    };
                    line[x].wrapping_add(pred)
                }
                other => panic!("filter {other}"),
            };
            img[y * stride + x] = v;
        }
    }
    let pixels = img
        .chunks(channels)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    Image {
        width,
        height,
        pixels,
    }
}

/// Variance of the grey level and the share of non-white pixels.
fn ink(img: &Image) -> (f64, f64) {
    let n = (img.width * img.height) as f64;
    let grey: Vec<f64> = img
        .pixels
        .chunks(3)
        .map(|p| (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0)
        .collect();
    let mean = grey.iter().sum::<f64>() / n;
    let var = grey.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / n;
    let inked = img
        .pixels
        .chunks(3)
        .filter(|p| p.iter().any(|&c| c < 250))
        .count() as f64
        / n;
    (var, inked)
}

fn count_colour(img: &Image, rgb: [u8; 3], tolerance: u8) -> usize {
    img.pixels
        .chunks(3)
        .filter(|p| (0..3).all(|i| p[i].abs_diff(rgb[i]) <= tolerance))
        .count()
}

fn names(paths: &[PathBuf]) -> Vec<String> {
    paths
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn a_full_run_folder_gets_every_plot_valid_and_inked() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_run(dir.path(), true, 0.0);
    let written = report::render(dir.path()).expect("render succeeds");
    assert_eq!(
        names(&written),
        [
            PATHS_PNG,
            DISTANCES_PNG,
            GOAL_ERROR_PNG,
            ORIENTATION_PNG,
            OBSTACLES_PNG,
            UGV_CLUSTER_PNG,
            SAFETY_PNG
        ]
    );
    for path in &written {
        assert!(path.starts_with(dir.path()));
        let img = read_png(path);
        let expected = if path.ends_with(PATHS_PNG) {
            PATHS_SIZE
        } else {
            SERIES_SIZE
        };
        assert_eq!((img.width, img.height), expected, "{}", path.display());
        let (var, inked) = ink(&img);
        // A blank white canvas has variance 0; axes, text and series give
        // hundreds. Most of a plot is still background.
        assert!(var > 100.0, "{}: grey variance {var:.1}", path.display());
        assert!(
            (0.02..0.6).contains(&inked),
            "{}: {:.1}% of the pixels are inked",
            path.display(),
            100.0 * inked
        );
    }
    // The first palette colour (uav1's path, the first series) is drawn.
    let paths = read_png(&written[0]);
    assert!(
        count_colour(&paths, [31, 119, 180], 10) > 200,
        "uav1's path is missing"
    );
    // The obstacles are drawn as filled grey discs.
    assert!(
        count_colour(&paths, [170, 170, 170], 30) > 500,
        "no obstacle disc"
    );
}

/// A run gets the safety plot, with the closest pair, the separation line
/// and the filter's correction.
#[test]
fn a_run_with_the_filter_gets_the_safety_plot() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_run(dir.path(), false, 0.05);
    let written = report::render(dir.path()).expect("render succeeds");
    assert_eq!(names(&written), [PATHS_PNG, DISTANCES_PNG, SAFETY_PNG]);
    let img = read_png(&written[2]);
    assert_eq!((img.width, img.height), SERIES_SIZE);
    // The closest pair (first palette colour), the separation (dashed red)
    // and the correction (third palette colour) are drawn.
    for (what, rgb) in [
        ("closest pair", [31, 119, 180]),
        ("separation", [200, 60, 60]),
        ("correction", [44, 160, 44]),
    ] {
        assert!(count_colour(&img, rgb, 10) > 200, "no {what} line");
    }
}

/// A folder written before the safety filter (no `safe_*` columns) still
/// reads, and gets every plot but the safety one.
#[test]
fn a_folder_without_the_filter_columns_gets_no_safety_plot() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_run(dir.path(), false, 0.0);
    let file = dir.path().join("trajectory.csv");
    let text = std::fs::read_to_string(&file).unwrap();
    let mut out = String::new();
    for line in text.lines() {
        let fields: Vec<&str> = line.split(',').collect();
        let n = fields.len();
        // safe_x, safe_y, safe_z are the three before `neighbours`.
        let kept: Vec<&str> = fields[..n - 4]
            .iter()
            .chain(&fields[n - 1..])
            .copied()
            .collect();
        writeln!(out, "{}", kept.join(",")).unwrap();
    }
    assert!(!out.contains("safe_"));
    std::fs::write(&file, out).unwrap();
    let written = report::render(dir.path()).expect("render succeeds");
    assert_eq!(names(&written), [PATHS_PNG, DISTANCES_PNG]);
}

#[test]
fn a_bare_run_gets_only_the_plots_that_apply() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_run(dir.path(), false, 0.0);
    let written = report::render(dir.path()).expect("render succeeds");
    assert_eq!(names(&written), [PATHS_PNG, DISTANCES_PNG, SAFETY_PNG]);
    for path in &written {
        let (var, _) = ink(&read_png(path));
        assert!(var > 100.0, "{}: grey variance {var:.1}", path.display());
    }
}

#[test]
fn rendering_twice_gives_identical_files() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_run(dir.path(), true, 0.0);
    let first: Vec<Vec<u8>> = report::render(dir.path())
        .unwrap()
        .iter()
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    let second: Vec<Vec<u8>> = report::render(dir.path())
        .unwrap()
        .iter()
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    assert!(first == second, "the plots differ between two renders");
}

#[test]
fn a_missing_trajectory_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let err = report::render(dir.path()).expect_err("no trajectory.csv");
    assert!(format!("{err:#}").contains("trajectory.csv"), "{err:#}");
}

#[test]
fn a_malformed_number_is_an_error_naming_the_column_and_line() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_run(dir.path(), false, 0.0);
    let path = dir.path().join("trajectory.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let broken = text.replacen(",uav2,uav,", ",uav2,uav,oops", 1);
    std::fs::write(&path, broken).unwrap();
    let err = format!("{:#}", report::render(dir.path()).expect_err("bad x"));
    assert!(err.contains("`x`") && err.contains("line 3"), "{err}");
}

#[test]
fn the_png_reader_decodes_a_known_image() {
    // A 2x1 RGB image, red then green, stored uncompressed (a deflate
    // "stored" block), so the decoder is checked against hand-made bytes.
    let raw = [0u8, 255, 0, 0, 0, 255, 0];
    let mut z = vec![0x78, 0x01, 0x01];
    z.extend_from_slice(&(raw.len() as u16).to_le_bytes());
    z.extend_from_slice(&(!(raw.len() as u16)).to_le_bytes());
    z.extend_from_slice(&raw);
    z.extend_from_slice(&[0, 0, 0, 0]); // Adler-32, not checked
    let chunk = |kind: &[u8], body: &[u8]| {
        let mut c = (body.len() as u32).to_be_bytes().to_vec();
        c.extend_from_slice(kind);
        c.extend_from_slice(body);
        c.extend_from_slice(&[0, 0, 0, 0]); // CRC, not checked
        c
    };
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend(chunk(b"IHDR", &[0, 0, 0, 2, 0, 0, 0, 1, 8, 2, 0, 0, 0]));
    png.extend(chunk(b"IDAT", &z));
    png.extend(chunk(b"IEND", &[]));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.png");
    std::fs::write(&path, png).unwrap();
    let img = read_png(&path);
    assert_eq!((img.width, img.height), (2, 1));
    assert_eq!(img.pixels, [255, 0, 0, 0, 255, 0]);
}
