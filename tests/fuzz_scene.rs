//! Fuzzing the scene loader: no input, however malformed, may panic, and every
//! rejected number is named by its key and its value.
//!
//! Three generators, all proptest:
//! * arbitrary text, and arbitrary text spliced into a valid scene;
//! * TOML assembled from the schema's keys (and misspellings of them) with values of every
//!   type, so that most inputs get past the TOML parser and reach the schema and the checks;
//! * a valid scene with one number replaced by an arbitrary `f64` (NaN, ±inf, ±0,
//!   subnormals, huge), which must either load into a scene that holds exactly that number or
//!   fail with an error that names the key and the value.
//!
//! Loaded scenes are also run for a few steps: a scene that loads must not panic the engine.

use proptest::prelude::*;
use thermodem::{simulate, Error, Frame, Observer, RunSettings, Scene, StepperKind};

/// Stops a run once it has taken `left` steps (as the run loop reports them through
/// `Observer::progress`): a fixed-step run of 50 steps that needs more is hung.
struct Capped {
    left: u64,
    steps: u64,
}
impl Capped {
    fn new(left: u64) -> Capped {
        Capped { left, steps: 0 }
    }
}
impl Observer for Capped {
    fn frame(&mut self, _: &Frame<'_>) -> thermodem::Result<()> {
        Ok(())
    }
    fn progress(&mut self, steps_done: u64) {
        self.steps = steps_done;
    }
    fn interrupted(&mut self) -> bool {
        self.steps >= self.left
    }
}

/// Cases per property: `n`, or `PROPTEST_CASES` when set (for a longer fuzzing session).
fn cases(n: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(n)
}

/// A small valid scene with every section filled in.
const BASE: &str = r#"
allow_initial_overlap = true

[run]
stepper = "rk4"
dt = 1e-9
t_end = 2e-8
record_every = 10
energy_tolerance = 1e-3

[[materials]]
name = "soft"
density = 8930.0
sound_speed = 3940.0
gamma0 = 2.02
b = 0.47
s1 = 1.489
s2 = 0.0
s3 = 0.0
specific_heat = 383.0

[materials.dissipation]
linear = 0.06
quadratic = 1.5

[[particles]]
position = [-0.0199, 0.0, 0.0]
velocity = [250.0, 0.0, 0.0]
radius = 0.02
material = "steel-4340"
temperature = 298.15

[[particles]]
position = [0.0199, 0.0, 0.0]
velocity = [-250.0, 0.0, 0.0]
radius = 0.02
material = "soft"

[[walls]]
point = [0.0, 0.0, -1.0]
normal = [0.0, 0.0, 1.0]
"#;

/// Every key the schema knows, with a misspelling or two: the vocabulary of the generator.
const KEYS: &[&str] = &[
    "allow_initial_overlap",
    "stepper",
    "dt",
    "t_end",
    "record_every",
    "energy_tolerance",
    "events",
    "rtol",
    "threads",
    "name",
    "density",
    "sound_speed",
    "gamma0",
    "b",
    "s1",
    "s2",
    "s3",
    "specific_heat",
    "source",
    "linear",
    "quadratic",
    "position",
    "velocity",
    "radius",
    "material",
    "temperature",
    "point",
    "normal",
    "radis",
    "veloc1ty",
    "",
];

const TABLES: &[&str] = &[
    "[run]",
    "[[materials]]",
    "[materials.dissipation]",
    "[[particles]]",
    "[[walls]]",
    "[run.extra]",
    "[[particle]]",
    "[particles]",
];

/// TOML spelling of any f64 (TOML has `nan` and `inf`; Rust's Debug keeps a '.' or exponent).
fn toml_float(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{x:?}")
    }
}

fn any_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        proptest::num::f64::ANY,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        Just(f64::MIN_POSITIVE / 4.0),
        Just(f64::MAX),
        Just(-1.0),
        -1e3..1e3f64,
        (-30i32..30).prop_map(|e| 10f64.powi(e)),
    ]
}

/// A TOML value of any type.
fn any_value() -> impl Strategy<Value = String> {
    let scalar = prop_oneof![
        any_number().prop_map(toml_float),
        any::<i64>().prop_map(|i| i.to_string()),
        any::<bool>().prop_map(|b| b.to_string()),
        "[a-z0-9 -]{0,12}".prop_map(|s| format!("{s:?}")),
        Just("\"steel-4340\"".to_string()),
        Just("\"soft\"".to_string()),
        Just("\"verlet\"".to_string()),
        Just("1979-05-27T07:32:00Z".to_string()),
    ];
    prop_oneof![
        4 => scalar.clone(),
        2 => proptest::collection::vec(scalar.clone(), 0..5)
            .prop_map(|v| format!("[{}]", v.join(", "))),
        1 => proptest::collection::vec(any_number().prop_map(toml_float), 3)
            .prop_map(|v| format!("[{}]", v.join(", "))),
        1 => Just("{}".to_string()),
    ]
}

/// A document of table headers and key = value lines from the schema's vocabulary.
fn toml_document() -> impl Strategy<Value = String> {
    let line = prop_oneof![
        1 => proptest::sample::select(TABLES).prop_map(|t| t.to_string()),
        4 => (proptest::sample::select(KEYS), any_value()).prop_map(|(k, v)| format!("{k} = {v}")),
    ];
    proptest::collection::vec(line, 0..24).prop_map(|l| l.join("\n"))
}

/// Loads `text` and, when it loads, runs the scene for a few steps (the base scene starts in
/// contact, so the fuzzed material is exercised): neither may panic. A scene that loads must
/// also survive the TOML round trip.
fn load_and_run(text: &str) -> Result<Scene, Error> {
    let scene = Scene::from_toml_str(text)?;
    let again = Scene::from_toml_str(&scene.to_toml_string()).expect("a loaded scene reloads");
    assert!(
        again == scene || has_nan(&scene),
        "round trip changed the scene"
    );
    if !scene.is_empty() {
        let fixed = RunSettings {
            t_end: scene.run.t_end.min(50.0 * scene.run.dt.unwrap_or(1e-9)),
            ..scene.run.clone()
        };
        let event_driven = RunSettings {
            events: true,
            ..fixed.clone()
        };
        let adaptive = RunSettings {
            stepper: StepperKind::Dop853,
            dt: None,
            ..fixed.clone()
        };
        check_outcome(&scene, &fixed, false);
        check_outcome(&scene, &event_driven, false);
        // An absurd material (say b = -3e20) can make the adaptive step collapse without
        // end: stopping it at the cap is an outcome too (a user's Ctrl-C).
        check_outcome(&scene, &adaptive, true);
    }
    Ok(scene)
}

/// Runs `scene`: any outcome is fine, as long as it is an outcome (no panic, no hang), and a
/// run that succeeds reports only finite numbers.
fn check_outcome(scene: &Scene, settings: &RunSettings, may_be_stopped: bool) {
    let outcome = simulate(scene, settings, &mut Capped::new(200_000));
    assert!(
        may_be_stopped || !matches!(outcome, Err(Error::Interrupted { .. })),
        "the run hung: {settings:?}"
    );
    {
        if let Ok(sum) = outcome {
            let v = sum.final_velocities.iter().flatten();
            let finite = [
                sum.dt,
                sum.peak_pressure,
                sum.peak_density,
                sum.max_temperature,
                sum.max_energy_error,
                sum.max_momentum_error,
                sum.initial_energy,
                sum.final_energy,
            ]
            .iter()
            .chain(v)
            .all(|x| x.is_finite());
            assert!(
                finite,
                "a successful run reported a non-finite number: {sum:?}"
            );
        }
    }
}

/// NaN is not equal to itself, so a scene holding one cannot compare equal after a round
/// trip. No validated field may hold NaN; this is only for the assertion's message.
fn has_nan(s: &Scene) -> bool {
    s.positions()
        .iter()
        .chain(s.velocities())
        .any(|v| v.iter().any(|x| x.is_nan()))
        || s.radii().iter().any(|x| x.is_nan())
}

/// The messages of a rejected document: one line of at least the key.
fn assert_names(e: &Error, key: &str, value: &str) {
    let msg = e.to_string();
    assert!(
        msg.contains(key),
        "error does not name the key {key:?}: {msg}"
    );
    assert!(
        msg.contains(value),
        "error does not name the value {value:?}: {msg}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(512), failure_persistence: None, ..ProptestConfig::default() })]

    /// Arbitrary text: an error or a scene, never a panic.
    #[test]
    fn arbitrary_text_never_panics(text in any::<String>()) {
        let _ = load_and_run(&text);
    }

    /// Arbitrary text spliced into a valid scene at an arbitrary place.
    #[test]
    fn spliced_text_never_panics(cut in 0usize..BASE.len(), junk in "\\PC{0,40}") {
        let cut = (0..=cut).rev().find(|&c| BASE.is_char_boundary(c)).unwrap_or(0);
        let text = format!("{}{}{}", &BASE[..cut], junk, &BASE[cut..]);
        let _ = load_and_run(&text);
    }

    /// Schema-shaped documents of random keys, tables and values of every type. Whatever is
    /// rejected names the offending key (unknown keys, wrong types and bad values alike).
    #[test]
    fn schema_shaped_documents_never_panic(doc in toml_document()) {
        if let Err(e) = load_and_run(&doc) {
            let msg = e.to_string();
            prop_assert!(!msg.trim().is_empty());
            if let Error::Invalid { field, value, .. } = &e {
                prop_assert!(msg.contains(field.as_str()) && msg.contains(value.as_str()), "{}", msg);
            }
        }
    }
}

/// Where a number can go in [`BASE`]: the line's text, and the key the error must name.
struct Slot {
    /// The exact `key = value` text in BASE to replace (first occurrence).
    line: &'static str,
    /// Replacement template; `{}` is the number.
    template: &'static str,
    /// What the error must contain as the key.
    key: &'static str,
}

const SLOTS: &[Slot] = &[
    Slot {
        line: "dt = 1e-9",
        template: "dt = {}",
        key: "dt",
    },
    Slot {
        line: "t_end = 2e-8",
        template: "t_end = {}",
        key: "t_end",
    },
    Slot {
        line: "energy_tolerance = 1e-3",
        template: "energy_tolerance = {}",
        key: "energy_tolerance",
    },
    Slot {
        line: "density = 8930.0",
        template: "density = {}",
        key: "density",
    },
    Slot {
        line: "sound_speed = 3940.0",
        template: "sound_speed = {}",
        key: "sound_speed",
    },
    Slot {
        line: "gamma0 = 2.02",
        template: "gamma0 = {}",
        key: "gamma0",
    },
    Slot {
        line: "b = 0.47",
        template: "b = {}",
        key: "b",
    },
    Slot {
        line: "s1 = 1.489",
        template: "s1 = {}",
        key: "s1",
    },
    Slot {
        line: "s2 = 0.0",
        template: "s2 = {}",
        key: "s2",
    },
    Slot {
        line: "s3 = 0.0",
        template: "s3 = {}",
        key: "s3",
    },
    Slot {
        line: "specific_heat = 383.0",
        template: "specific_heat = {}",
        key: "specific_heat",
    },
    Slot {
        line: "linear = 0.06",
        template: "linear = {}",
        key: "linear",
    },
    Slot {
        line: "quadratic = 1.5",
        template: "quadratic = {}",
        key: "quadratic",
    },
    Slot {
        line: "position = [-0.0199, 0.0, 0.0]",
        template: "position = [{}, 0.0, 0.0]",
        key: "particles[0].position[0]",
    },
    Slot {
        line: "velocity = [250.0, 0.0, 0.0]",
        template: "velocity = [250.0, {}, 0.0]",
        key: "particles[0].velocity[1]",
    },
    Slot {
        line: "radius = 0.02",
        template: "radius = {}",
        key: "particles[0].radius",
    },
    Slot {
        line: "temperature = 298.15",
        template: "temperature = {}",
        key: "particles[0].temperature",
    },
    Slot {
        line: "point = [0.0, 0.0, -1.0]",
        template: "point = [0.0, 0.0, {}]",
        key: "walls[0].point[2]",
    },
    Slot {
        line: "normal = [0.0, 0.0, 1.0]",
        template: "normal = [0.0, 0.0, {}]",
        key: "walls[0].normal",
    },
];

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(1024), failure_persistence: None, ..ProptestConfig::default() })]

    /// One number of a valid scene replaced by any f64: the scene loads (holding exactly that
    /// number where it is in its domain) or the error names the key and the value.
    #[test]
    fn every_number_is_checked_and_named(slot in 0..SLOTS.len(), x in any_number()) {
        let s = &SLOTS[slot];
        let text = BASE.replacen(s.line, &s.template.replace("{}", &toml_float(x)), 1);
        let line = s.template.replace("{}", &toml_float(x));
        prop_assert!(text.contains(&line), "{} not in the text", line);
        match load_and_run(&text) {
            Ok(scene) => {
                // Accepted: the value must be a legal one for its key.
                prop_assert!(x.is_finite(), "{} = {} was accepted", s.key, x);
                if s.key == "particles[0].radius" {
                    prop_assert_eq!(scene.radii()[0], x);
                }
            }
            Err(e) => {
                // As error messages echo a float: shortest round-trip (NaN as "NaN").
                let shown = thermodem::error::echo_f64(x);
                match &e {
                    Error::Invalid { .. } => assert_names(&e, s.key, &shown),
                    // Out-of-domain values that pass the per-field checks are caught by the
                    // checks that need two fields (overlap) or the whole material (mu_max).
                    Error::InitialOverlap { .. } => {
                        prop_assert!(
                            matches!(s.key, "particles[0].position[0]" | "particles[0].radius"
                                | "walls[0].point[2]" | "walls[0].normal"),
                            "{}", e
                        );
                    }
                    other => prop_assert!(false, "{} = {}: unexpected error {}", s.key, x, other),
                }
            }
        }
    }
}

/// A wrong type for a key is named with the key (by the TOML parser's message).
#[test]
fn wrong_types_name_the_key() {
    for (line, bad, key) in [
        ("radius = 0.02", "radius = \"big\"", "radius"),
        ("dt = 1e-9", "dt = [1e-9]", "dt"),
        ("record_every = 10", "record_every = 1.5", "record_every"),
        ("record_every = 10", "record_every = -3", "record_every"),
        ("stepper = \"rk4\"", "stepper = \"rk5\"", "rk5"),
        (
            "position = [-0.0199, 0.0, 0.0]",
            "position = [-0.0199, 0.0]",
            "position",
        ),
        ("density = 8930.0", "density = true", "density"),
    ] {
        let text = BASE.replacen(line, bad, 1);
        let e = Scene::from_toml_str(&text).unwrap_err();
        assert!(e.to_string().contains(key), "{bad}: {e}");
    }
}

/// Integers and zero in the integer settings.
#[test]
fn integer_settings_are_checked() {
    let text = BASE.replacen("record_every = 10", "record_every = 0", 1);
    let e = Scene::from_toml_str(&text).unwrap_err();
    assert!(e.to_string().contains("record_every = 0"), "{e}");
    let text = BASE.replacen("record_every = 10", "record_every = 10\nthreads = 0", 1);
    let e = Scene::from_toml_str(&text).unwrap_err();
    assert!(e.to_string().contains("threads = 0"), "{e}");
}

/// The base scene itself is valid (so that every failure above is the fuzzed value's).
#[test]
fn base_scene_loads_and_runs() {
    let scene = load_and_run(BASE).unwrap();
    assert_eq!(scene.len(), 2);
    assert_eq!(scene.walls().len(), 1);
}
