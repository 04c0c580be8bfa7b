//! The cell list finds exactly the pairs brute force finds ("Must show").
//!
//! Property tests over random polydisperse scenes, including particles on cell edges (on a
//! lattice of the cell size), at the domain's corners (which set the grid's bounding box),
//! coincident particles, far-from-origin coordinates and sparse, spread-out scenes that hit
//! the grid's cell cap. After small moves (within half the skin) the lists must not be
//! rebuilt and must still hold every contact; after a large move they must be rebuilt.

use nalgebra::Vector3;
use proptest::prelude::*;
use std::collections::BTreeSet;
use thermodem::model::{Eval, Model};
use thermodem::neighbours::{self, BruteForce, CellList, NeighbourLists, NeighbourSearch};
use thermodem::{Material, Scene};

type Pairs = BTreeSet<(usize, usize)>;

/// Brute-force pairs (i < j) with d² < (r_i + r_j + extra)², the predicate the lists use.
fn brute_pairs(pos: &[Vector3<f64>], radius: &[f64], extra: f64) -> Pairs {
    let mut out = Pairs::new();
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let d = pos[i] - pos[j];
            let d2 = d.x * d.x + d.y * d.y + d.z * d.z;
            let cut = radius[i] + radius[j] + extra;
            if d2 < cut * cut {
                out.insert((i, j));
            }
        }
    }
    out
}

fn list_pairs(l: &NeighbourLists) -> Pairs {
    l.pairs().collect()
}

/// Structural invariants: `slot` inverts `order`, lists are symmetric, sorted, self-free.
fn check_structure(l: &NeighbourLists) {
    let n = l.len();
    assert_eq!(l.slot.len(), n);
    assert_eq!(l.start.len(), n + 1);
    for k in 0..n {
        assert_eq!(l.slot[l.order[k] as usize] as usize, k);
        let p = l.of_slot(k);
        assert!(p.windows(2).all(|w| w[0] < w[1]), "slot {k}: {p:?}");
        for &m in p {
            assert_ne!(m as usize, k);
            assert!(l.of_slot(m as usize).contains(&(k as u32)), "asymmetric");
        }
    }
}

#[derive(Debug, Clone)]
struct Case {
    pos: Vec<Vector3<f64>>,
    radius: Vec<f64>,
    skin: f64,
}

/// A random polydisperse scene. Each particle is one of: uniform in the box; on the lattice of
/// the nominal cell size (cell edges and corners); at a corner of the box; a copy of an earlier
/// particle. `offset` moves everything far from the origin; `spread` > 1 scatters the box.
fn case() -> impl Strategy<Value = Case> {
    (
        1usize..90,
        1e-3f64..1.0,
        1.0f64..10.0,
        0.0f64..0.5,
        prop_oneof![Just(0.0), -1e6f64..1e6],
        prop_oneof![3 => Just(1.0), 1 => 1.0f64..1e4],
        any::<u64>(),
    )
        .prop_map(|(n, r_max, ratio, skin_frac, offset, spread, seed)| {
            let mut rng = seed | 1;
            let mut u = move || {
                // xorshift64*: deterministic per case, so failures shrink and replay.
                rng ^= rng >> 12;
                rng ^= rng << 25;
                rng ^= rng >> 27;
                (rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
            };
            let skin = skin_frac * 2.0 * r_max;
            let h = 2.0 * r_max + skin;
            let side = 4.0 * h * spread;
            let o = Vector3::repeat(offset * r_max);
            let mut pos: Vec<Vector3<f64>> = Vec::with_capacity(n);
            let mut radius = Vec::with_capacity(n);
            for i in 0..n {
                let kind = (u() * 4.0) as usize;
                let x = match kind {
                    0 => o + Vector3::new(u(), u(), u()) * side,
                    1 => {
                        let m = (side / h).max(1.0);
                        o + Vector3::new((u() * m).floor(), (u() * m).floor(), (u() * m).floor())
                            * h
                    }
                    2 => {
                        let c = (u() * 8.0) as usize;
                        o + Vector3::new(
                            (c & 1) as f64 * side,
                            ((c >> 1) & 1) as f64 * side,
                            ((c >> 2) & 1) as f64 * side,
                        )
                    }
                    _ if i > 0 => pos[(u() * i as f64) as usize],
                    _ => o,
                };
                pos.push(x);
                radius.push(r_max * (1.0 / ratio + (1.0 - 1.0 / ratio) * u()));
            }
            // The largest radius is r_max exactly, so the nominal cell size is h.
            radius[0] = r_max;
            Case { pos, radius, skin }
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    #[test]
    fn cell_list_finds_exactly_the_brute_force_pairs(c in case()) {
        let mut cl = CellList::new(c.skin);
        prop_assert!(cl.update(&c.pos, &c.radius, false));
        check_structure(cl.lists());
        let want = brute_pairs(&c.pos, &c.radius, c.skin);
        prop_assert_eq!(list_pairs(cl.lists()), want);
        let [nx, ny, nz] = cl.dims();
        prop_assert!(nx * ny * nz <= (2 * c.pos.len()).max(64), "dims {:?}", cl.dims());
        // The parallel build gives the same lists.
        let mut cp = CellList::new(c.skin);
        cp.update(&c.pos, &c.radius, true);
        prop_assert_eq!(&cp.lists().list, &cl.lists().list);
        prop_assert_eq!(&cp.lists().order, &cl.lists().order);
    }

    #[test]
    fn lists_stay_valid_within_half_the_skin_and_rebuild_beyond(c in case(), seed in any::<u64>()) {
        prop_assume!(c.skin > 0.0);
        let mut cl = CellList::new(c.skin);
        cl.update(&c.pos, &c.radius, false);
        // Move every particle by less than half the skin in a pseudo-random direction.
        let mut s = seed | 1;
        let moved: Vec<Vector3<f64>> = c.pos.iter().map(|x| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let a = (s >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU;
            let b = ((s >> 7) & 0xffff) as f64 / 65536.0 * std::f64::consts::PI;
            x + 0.49 * c.skin * Vector3::new(b.sin() * a.cos(), b.sin() * a.sin(), b.cos())
        }).collect();
        prop_assert!(!cl.update(&moved, &c.radius, false), "rebuilt within half the skin");
        let contacts = brute_pairs(&moved, &c.radius, 0.0);
        let have = list_pairs(cl.lists());
        prop_assert!(contacts.is_subset(&have), "missing contacts: {:?}",
            contacts.difference(&have).collect::<Vec<_>>());
        // One particle past half the skin: rebuilt, and exact again.
        let mut far = moved.clone();
        far[0] = c.pos[0] + Vector3::new(0.51 * c.skin, 0.0, 0.0);
        prop_assert!(cl.update(&far, &c.radius, false));
        prop_assert_eq!(cl.builds(), 2);
        prop_assert_eq!(list_pairs(cl.lists()), brute_pairs(&far, &c.radius, c.skin));
    }

    #[test]
    fn brute_force_lists_every_pair(c in case()) {
        let mut bf = BruteForce::default();
        prop_assert!(bf.update(&c.pos, &c.radius, false));
        prop_assert!(!bf.update(&c.pos, &c.radius, false));
        check_structure(bf.lists());
        let n = c.pos.len();
        prop_assert_eq!(list_pairs(bf.lists()).len(), n * (n - 1) / 2);
    }
}

/// A random polydisperse two-material scene, as a `Scene`.
fn scene_of(c: &Case) -> Scene {
    let steel = Material::steel_4340();
    let soft = Material {
        name: "test-soft".into(),
        density: 2700.0,
        sound_speed: 5200.0,
        gamma0: 2.0,
        b: 0.48,
        s1: 1.4,
        specific_heat: 900.0,
        ..Material::steel_4340()
    };
    let mut s = Scene::new();
    s.allow_initial_overlap = true;
    for (i, (x, &r)) in c.pos.iter().zip(&c.radius).enumerate() {
        let m = if i % 3 == 0 { &soft } else { &steel };
        s.add_particle((*x).into(), [0.0; 3], r, m, 298.15).unwrap();
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    /// The model's contact volumes and counts are the same with either search: the same
    /// contacts (counts exactly), summed in a different order (volumes to round-off).
    #[test]
    fn model_volumes_agree_between_searches(c in case()) {
        // Keep volumes positive: mild overlaps only (shrink the radii of near-coincident ones).
        // Coincident spheres would collapse each other's volume: drop exact copies. Then cap
        // each radius at 0.55 of the distance to the nearest other centre, so that many
        // spheres touch but no overlap exceeds a tenth of the centre distance.
        let mut c = c;
        let mut seen = BTreeSet::new();
        let keep: Vec<usize> = (0..c.pos.len())
            .filter(|&i| seen.insert(c.pos[i].map(f64::to_bits).as_slice().to_vec()))
            .collect();
        c.pos = keep.iter().map(|&i| c.pos[i]).collect();
        c.radius = keep.iter().map(|&i| c.radius[i]).collect();
        for i in 0..c.pos.len() {
            let d_nn = (0..c.pos.len())
                .filter(|&j| j != i)
                .map(|j| (c.pos[i] - c.pos[j]).norm())
                .fold(f64::INFINITY, f64::min);
            c.radius[i] = c.radius[i].min(0.55 * d_nn);
        }
        let scene = scene_of(&c);
        let mut a = Model::with_search(&scene, Box::new(BruteForce::default()));
        let mut b = Model::with_search(&scene, Box::new(CellList::for_radii(scene.radii())));
        let (mut ea, mut eb) = (Eval::new(&a.props), Eval::new(&b.props));
        let ra = a.volumes(scene.positions(), 0.0, &mut ea);
        let rb = b.volumes(scene.positions(), 0.0, &mut eb);
        prop_assert_eq!(ra.is_ok(), rb.is_ok());
        prop_assume!(ra.is_ok());
        prop_assert_eq!(&ea.contacts, &eb.contacts);
        let touching = ea.contacts.iter().filter(|&&k| k > 0).count();
        prop_assert_eq!(touching, ea.particles_in_contact);
        for i in 0..scene.len() {
            let v0 = a.props.rest_volume[i];
            prop_assert!((ea.volume[i] - eb.volume[i]).abs() <= 1e-14 * v0,
                "particle {}: {} vs {}", i, ea.volume[i], eb.volume[i]);
        }
    }
}

#[test]
fn auto_picks_brute_force_only_for_small_scenes() {
    let small = vec![1.0; neighbours::BRUTE_FORCE_BELOW - 1];
    let large = vec![1.0; neighbours::BRUTE_FORCE_BELOW];
    assert_eq!(neighbours::auto(&small).name(), "brute-force");
    assert_eq!(neighbours::auto(&large).name(), "cell-list");
}

#[test]
fn fcc_bed_has_twelve_candidates_in_the_interior() {
    let bed = thermodem::scenes::FccBed {
        cells: [4, 4, 4],
        ..Default::default()
    };
    let scene = bed.build().unwrap();
    let mut cl = CellList::for_radii(scene.radii());
    cl.update(scene.positions(), scene.radii(), false);
    let l = cl.lists();
    let counts: Vec<usize> = (0..scene.len()).map(|i| l.partners(i).count()).collect();
    assert_eq!(*counts.iter().max().unwrap(), 12);
    // Interior sites: every one of the 12 nearest neighbours exists.
    let a = bed.lattice_constant();
    let lo = scene
        .positions()
        .iter()
        .fold(f64::INFINITY, |m, x| m.min(x.min()));
    let hi = scene
        .positions()
        .iter()
        .fold(f64::NEG_INFINITY, |m, x| m.max(x.max()));
    for (i, x) in scene.positions().iter().enumerate() {
        if x.iter().all(|&c| c > lo + 0.6 * a && c < hi - 0.6 * a) {
            assert_eq!(counts[i], 12, "interior particle {i}");
        }
    }
}

#[test]
fn non_finite_positions_do_not_break_the_build() {
    let mut pos = vec![Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.5, 0.0, 0.0)];
    pos.push(Vector3::new(f64::NAN, 0.0, 0.0));
    pos.push(Vector3::new(f64::INFINITY, 1.0, 0.0));
    let radius = vec![1.0; 4];
    let mut cl = CellList::new(0.1);
    cl.update(&pos, &radius, false);
    assert_eq!(list_pairs(cl.lists()), Pairs::from([(0, 1)]));
}
