//! Fuzz target for study input: arbitrary study files and command-line overrides fed
//! through parsing, validation and the model (mesh, modal solve, the `modes` report with
//! the bare-beam comparison and the sampled shapes).
//!
//! Studies are random subsets of the real keys (taken from the serialised default study,
//! so every key is covered), each with a value that is plausible for the key (the default
//! scaled by 10^±3, zero, negated, integer-valued), extreme (NaN, ±Inf, 1e308, 5e-324), of
//! the wrong type (bool, string, array, table) or a random string; some keys are written
//! under the wrong table or with no table; unknown keys and garbage lines are mixed in. The
//! overrides are random `--placement`, `--elements`, `--boundary`, `--modes` values.
//!
//! Properties: no panic (proptest catches and shrinks one), no hang (each case under
//! [`CASE_LIMIT`] of wall time; element and mode counts are capped by validation), and
//! every `Ok` result finite: frequencies positive and ascending, shapes finite at all
//! sample points. Errors of every kind are fine; each outcome is counted and printed.
//!
//! The run is seeded (deterministic). `SFM_FUZZ_CASES=N` sets the number of cases
//! (default [`DEFAULT_CASES`], ~10 s in `cargo test --release`), `SFM_FUZZ_SEED=S` the seed;
//! `SFM_FUZZ_DEBUG=1` prints every parse and solver error with its input.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use sfm_place::config::{parse_study, Overrides, StudyFile};
use sfm_place::model::Boundary;
use sfm_place::workflow::{FrequencyMethod, ModesReport};

/// Cases of a default run.
const DEFAULT_CASES: u32 = 100_000;
/// Wall time allowed per case (the slowest valid case, 1000 elements and 30 modes, takes
/// well under 0.1 s; the limit leaves room for a loaded machine).
const CASE_LIMIT: Duration = Duration::from_secs(10);

/// Strings accepted by some enum key (mixed freely: the wrong enum is bad input too).
const ENUM_WORDS: [&str; 12] = [
    "clamped",
    "hub",
    "paper",
    "block-force",
    "consistent",
    "bryson",
    "discrete",
    "continuous",
    "physical",
    "scaled",
    "decoupled",
    "coupled",
];

/// The default word of the enum key `name` and the other value it accepts.
fn alternatives(name: &str, default: &str) -> [String; 2] {
    let other = match name {
        "boundary" => "hub",
        "kappa_model" => "block-force",
        "piezo_hub_coupling" => "paper",
        "preset" => "bryson",
        "lqr" => "continuous",
        "fast_state" => "scaled",
        "fast_design" => "coupled",
        _ => default,
    };
    [default.to_string(), other.to_string()]
}

/// One key of the study: its table (`""` for the top level), name and default value.
#[derive(Debug, Clone)]
struct Key {
    table: String,
    name: String,
    default: toml::Value,
}

/// Every key of the default study, from its serialised form.
fn keys() -> Vec<Key> {
    fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<Key>) {
        for (k, v) in t {
            match v {
                toml::Value::Table(sub) => {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&p, sub, out);
                }
                _ => out.push(Key {
                    table: prefix.to_string(),
                    name: k.clone(),
                    default: v.clone(),
                }),
            }
        }
    }
    // The reference study written out in full: every key, also those unset by default.
    let full = StudyFile::from(&sfm_place::model::Study::default());
    let t = toml::Table::try_from(full).expect("default study serialises");
    let mut out = Vec::new();
    walk("", &t, &mut out);
    out
}

/// Raw random material for one key's entry; [`render_value`] turns it into TOML text.
#[derive(Debug, Clone)]
struct Entry {
    key: usize,
    /// 0–35 plausible, 36 extreme, 37 wrong type, 38 random text, 39 misplaced.
    mode: u8,
    pick: u8,
    x: f64,
    word: String,
    arr: Vec<f64>,
}

fn entry() -> impl Strategy<Value = Entry> {
    (
        any::<usize>(),
        0u8..40,
        any::<u8>(),
        -1.0f64..1.0,
        "[ -~]{0,12}",
        prop::collection::vec(-0.05f64..0.45, 0..5),
    )
        .prop_map(|(key, mode, pick, x, word, arr)| Entry {
            key,
            mode,
            pick,
            x,
            word,
            arr,
        })
}

/// A float as TOML (NaN and infinities in TOML spelling).
fn float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{v:?}")
    }
}

fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

const EXTREMES: [f64; 9] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e308,
    -1e308,
    5e-324,
    -5e-324,
    0.0,
    -0.0,
];

/// The value text of `e` for key `k`.
fn render_value(k: &Key, e: &Entry) -> String {
    let p = e.pick as usize;
    match e.mode {
        0..=35 => match &k.default {
            toml::Value::Float(d) => {
                let d = if d.abs() > 0.0 { *d } else { 0.1 };
                match p % 6 {
                    0 => float(-d),
                    1 => float(0.0),
                    2 => format!("{}", (d * 10f64.powf(3.0 * e.x)).round() as i64),
                    _ => float(d * 10f64.powf(3.0 * e.x)),
                }
            }
            toml::Value::Integer(_) => {
                let choices: [i64; 12] = [0, 1, 2, 3, 4, 8, 10, 30, 31, 1000, 1001, 1_000_000_000];
                if p % 2 == 0 {
                    choices[p / 2 % choices.len()].to_string()
                } else {
                    // Mostly small meshes and mode counts, so the run stays quick.
                    ((e.x.abs() * 60.0) as i64).to_string()
                }
            }
            toml::Value::Boolean(_) => (p % 2 == 0).to_string(),
            toml::Value::String(_) if k.name == "name" => toml_string(&e.word),
            toml::Value::String(d) => {
                if k.name == "kappa_model" && p % 3 == 0 {
                    float(e.x * 0.1)
                } else if p % 8 == 0 {
                    toml_string(ENUM_WORDS[p / 8 % ENUM_WORDS.len()])
                } else {
                    toml_string(&alternatives(&k.name, d)[p % 2])
                }
            }
            toml::Value::Array(_) => {
                let scale = if k.name == "q" { 1e6 } else { 1.0 };
                let items: Vec<String> = e
                    .arr
                    .iter()
                    .enumerate()
                    .map(|(i, v)| {
                        if p % 7 == 0 && i == 0 {
                            float(EXTREMES[p % EXTREMES.len()])
                        } else {
                            float(v * scale)
                        }
                    })
                    .collect();
                format!("[{}]", items.join(", "))
            }
            other => other.to_string(),
        },
        36 => float(EXTREMES[p % EXTREMES.len()]),
        37 => match p % 6 {
            0 => "true".into(),
            1 => toml_string(&e.word),
            2 => "[1.0, \"x\"]".into(),
            3 => "{ a = 1 }".into(),
            4 => "1979-05-27".into(),
            _ => "-9223372036854775808".into(),
        },
        _ => e.word.clone(),
    }
}

/// Builds the study text: entries grouped by table (one entry per key), a misplaced entry
/// written under another table or at the top, and, each in about one case of eight, an
/// unknown key, an unknown nested key, a garbage line, a missing table header.
fn render_study(keys: &[Key], entries: &[Entry], extra: u8, garbage: &str) -> String {
    let mut tables: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut seen = std::collections::BTreeSet::new();
    for e in entries {
        if !seen.insert(e.key % keys.len()) {
            continue;
        }
        let k = &keys[e.key % keys.len()];
        let (table, value) = if e.mode == 39 {
            // Misplaced: under another key's table, with a plausible value.
            let other = &keys[(e.key / 7 + 1) % keys.len()];
            let plausible = Entry {
                mode: 0,
                ..e.clone()
            };
            (other.table.clone(), render_value(k, &plausible))
        } else {
            (k.table.clone(), render_value(k, e))
        };
        tables
            .entry(table)
            .or_default()
            .push(format!("{} = {value}", k.name));
    }
    let mut text = String::new();
    if let Some(top) = tables.remove("") {
        for line in top {
            text.push_str(&line);
            text.push('\n');
        }
    }
    for (i, (table, lines)) in tables.iter().enumerate() {
        // Now and then the header is left out, so the keys land in the previous table.
        if !((extra >> 3) & 7 == 0 && i == 1) {
            text.push_str(&format!("[{table}]\n"));
        }
        for line in lines {
            text.push_str(line);
            text.push('\n');
        }
    }
    if extra & 7 == 1 {
        text.push_str("unknown_key = 1\n");
    }
    if extra & 7 == 2 {
        text.push_str("[control.smc]\nunknown_nested = 2.0\n");
    }
    if extra & 7 == 3 {
        text.push_str(garbage);
        text.push('\n');
    }
    text
}

fn overrides() -> impl Strategy<Value = Overrides> {
    let counts = prop_oneof![
        Just(0usize),
        Just(1),
        Just(2),
        Just(4),
        Just(30),
        Just(31),
        Just(1000),
        Just(1001),
        Just(usize::MAX),
        1usize..60,
    ];
    (
        prop::option::of(prop::collection::vec(
            prop_oneof![-0.05f64..0.45, Just(f64::NAN), Just(f64::INFINITY)],
            0..4,
        )),
        prop::option::weighted(0.3, counts.clone()),
        prop::option::of(prop_oneof![Just(Boundary::Clamped), Just(Boundary::Hub)]),
        prop::option::weighted(0.3, counts),
    )
        .prop_map(|(placement, elements, boundary, modes)| Overrides {
            placement,
            elements,
            boundary,
            modes,
            feedback: None,
        })
}

/// Outcome counters.
#[derive(Default)]
struct Counts {
    cases: AtomicUsize,
    parse_err: AtomicUsize,
    invalid: AtomicUsize,
    solve_err: AtomicUsize,
    ok: AtomicUsize,
}

/// One input through the pipeline; `Err` with a description if a property fails.
fn run_case(text: &str, o: &Overrides, counts: &Counts) -> Result<(), String> {
    counts.cases.fetch_add(1, Ordering::Relaxed);
    let start = Instant::now();
    let mut raw = match parse_study(text, "fuzz.toml") {
        Ok(r) => r,
        Err(e) => {
            if !e.is_bad_input() {
                return Err(format!("parse error is not bad input: {e}"));
            }
            if std::env::var("SFM_FUZZ_DEBUG").is_ok() {
                eprintln!("PARSE {e}");
            }
            counts.parse_err.fetch_add(1, Ordering::Relaxed);
            return Ok(());
        }
    };
    raw.apply(o);
    let study = match raw.into_study("fuzz.toml") {
        Ok(s) => s,
        Err(e) => {
            if !e.is_bad_input() {
                return Err(format!("validation error is not bad input: {e}"));
            }
            counts.invalid.fetch_add(1, Ordering::Relaxed);
            return Ok(());
        }
    };
    let result = ModesReport::from_study(&study, FrequencyMethod::Fe);
    let elapsed = start.elapsed();
    if elapsed > CASE_LIMIT {
        return Err(format!("case took {elapsed:?}"));
    }
    match result {
        Err(e) => {
            if std::env::var("SFM_FUZZ_DEBUG").is_ok() {
                eprintln!("SOLVE {e}\n{text}{o:?}\n");
            }
            counts.solve_err.fetch_add(1, Ordering::Relaxed);
            Ok(())
        }
        Ok(r) => {
            counts.ok.fetch_add(1, Ordering::Relaxed);
            for f in [&r.frequencies_hz, &r.bare_frequencies_hz] {
                if f.len() != study.modes.count
                    || !f.iter().all(|v| v.is_finite() && *v > 0.0)
                    || !f.windows(2).all(|w| w[1] >= w[0])
                {
                    return Err(format!("bad frequencies {f:?}"));
                }
            }
            let finite = r.x.iter().all(|v| v.is_finite())
                && r.w.iter().flatten().all(|v| v.is_finite())
                && r.curvature.iter().flatten().all(|v| v.is_finite());
            if !finite {
                return Err("non-finite shape samples".into());
            }
            Ok(())
        }
    }
}

#[test]
fn fuzz_study_pipeline_works() {
    let cases: u32 = std::env::var("SFM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_CASES);
    let seed: u64 = std::env::var("SFM_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x5f3_2024);
    let mut seed_bytes = [0u8; 32];
    seed_bytes[..8].copy_from_slice(&seed.to_le_bytes());
    let config = Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 2000,
        ..Config::default()
    };
    let mut runner = TestRunner::new_with_rng(
        config,
        TestRng::from_seed(RngAlgorithm::ChaCha, &seed_bytes),
    );
    let keys = keys();
    assert!(
        keys.len() > 50,
        "every study key is fuzzed ({} keys)",
        keys.len()
    );
    let counts = Counts::default();
    let strategy = (
        prop::collection::vec(entry(), 0..10),
        any::<u8>(),
        "[ -~]{0,24}",
        overrides(),
    );
    let start = Instant::now();
    let result = runner.run(&strategy, |(entries, extra, garbage, o)| {
        let text = render_study(&keys, &entries, extra, &garbage);
        run_case(&text, &o, &counts).map_err(|why| {
            TestCaseError::fail(format!("{why}\n--- study ---\n{text}--- overrides {o:?}"))
        })
    });
    let n = |c: &AtomicUsize| c.load(Ordering::Relaxed);
    eprintln!(
        "fuzz_study: {} inputs executed in {:.1} s (seed {seed}, {cases} cases): {} parse errors, {} invalid, {} solver errors, {} solved",
        n(&counts.cases),
        start.elapsed().as_secs_f64(),
        n(&counts.parse_err),
        n(&counts.invalid),
        n(&counts.solve_err),
        n(&counts.ok),
    );
    if let Err(e) = result {
        panic!("{e}");
    }
    // The generator must reach every stage, or the run proves little.
    assert!(n(&counts.parse_err) > 0 && n(&counts.invalid) > 0 && n(&counts.ok) > 0);
}
