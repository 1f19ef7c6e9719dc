//! Every `.structuredslugs` file of the corpus against the `.slugsin` that slugs' own compiler
//! made from it: same variables (names, kinds, order) and semantically equal sections, checked
//! on many assignments of all variables, primed and unprimed (exhaustively for small specs).

use gr1::spec::{Node, Section, Spec};
use std::path::{Path, PathBuf};

/// SplitMix64: a small seeded generator, enough for sampling assignments.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// Values of every node of the arena on 64 assignments at once; `vals[2 * var + primed]`.
fn eval64(spec: &Spec, vals: &[u64]) -> Vec<u64> {
    let mut out: Vec<u64> = Vec::with_capacity(spec.exprs.len());
    for node in spec.exprs.nodes() {
        let v = match *node {
            Node::Const(b) => {
                if b {
                    !0
                } else {
                    0
                }
            }
            Node::Var { var, primed } => vals[2 * var + primed as usize],
            Node::Not(a) => !out[a.index()],
            Node::And(a, b) => out[a.index()] & out[b.index()],
            Node::Or(a, b) => out[a.index()] | out[b.index()],
            Node::Xor(a, b) => out[a.index()] ^ out[b.index()],
            Node::Iff(a, b) => !(out[a.index()] ^ out[b.index()]),
            Node::Implies(a, b) => !out[a.index()] | out[b.index()],
        };
        out.push(v);
    }
    out
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            collect(&p, out);
        } else if p.extension().is_some_and(|x| x == "structuredslugs") {
            out.push(p);
        }
    }
}

/// Compares one pair; returns how many 64-lane rounds were evaluated and whether the clause
/// lists matched one by one (stronger than the section conjunctions).
fn compare(structured: &Path, slugsin: &Path) -> Result<bool, String> {
    let a = gr1::parse::parse_file(structured).map_err(|e| e.to_string())?;
    let b = gr1::parse::parse_file(slugsin).map_err(|e| e.to_string())?;
    if a.variables != b.variables {
        let names = |s: &Spec| {
            s.variables
                .iter()
                .map(|v| format!("{}:{:?}", v.name, v.kind))
                .collect::<Vec<_>>()
        };
        return Err(format!(
            "variables differ:\n  structured {:?}\n  slugsin    {:?}",
            names(&a),
            names(&b)
        ));
    }
    let n = a.variables.len();
    let mut rng = Rng(0x5EED ^ (n as u64) << 17);
    // Exhaustive when all 2n primed/unprimed values fit in 16 bits, else 2,048 samples.
    let exhaustive = 2 * n <= 16;
    let rounds = if exhaustive {
        (1usize << (2 * n)).div_ceil(64)
    } else {
        32
    };
    let mut clausewise = Section::ALL
        .iter()
        .all(|&s| a.section(s).len() == b.section(s).len());
    for round in 0..rounds {
        let mut vals = vec![0u64; 2 * n];
        for (k, v) in vals.iter_mut().enumerate() {
            if exhaustive {
                for lane in 0..64 {
                    let j = round * 64 + lane;
                    if (j >> k) & 1 == 1 {
                        *v |= 1 << lane;
                    }
                }
            } else {
                *v = rng.next();
            }
        }
        if !exhaustive && round % 2 == 1 {
            // Half of the rounds: each primed copy equals its unprimed one on a random half of
            // the lanes, so that `x' = x`-like constraints are exercised too.
            for var in 0..n {
                let same = rng.next();
                vals[2 * var + 1] = (vals[2 * var] & same) | (vals[2 * var + 1] & !same);
            }
        }
        let va = eval64(&a, &vals);
        let vb = eval64(&b, &vals);
        for s in Section::ALL {
            let (ca, cb) = (a.section(s), b.section(s));
            let liveness = matches!(s, Section::EnvLiveness | Section::SysLiveness);
            if liveness && ca.len() != cb.len() {
                return Err(format!(
                    "[{}]: {} clauses vs {}",
                    s.header(),
                    ca.len(),
                    cb.len()
                ));
            }
            let conj = |c: &[gr1::spec::Clause], v: &[u64]| {
                c.iter().fold(!0u64, |acc, cl| acc & v[cl.root.index()])
            };
            if !liveness && conj(ca, &va) != conj(cb, &vb) {
                return Err(format!("[{}]: the conjunctions differ", s.header()));
            }
            if clausewise || liveness {
                for (i, (x, y)) in ca.iter().zip(cb).enumerate() {
                    if va[x.root.index()] != vb[y.root.index()] {
                        if liveness {
                            return Err(format!(
                                "[{}] clause {i} (line {} vs line {}) differs",
                                s.header(),
                                x.loc.line,
                                y.loc.line
                            ));
                        }
                        clausewise = false;
                    }
                }
            }
        }
    }
    Ok(clausewise)
}

/// The `.slugsin` that slugs' compiler made from `f`: the one beside it, except for
/// `tests/liveness_next`, whose `.slugsin` twin is a hand-written Boolean variant (regions
/// `r1`, `r2`); the compiled one is `liveness_next_int.slugsin` (`room@0.0.2`, `room@1`).
fn twin_of(f: &Path) -> PathBuf {
    if f.ends_with("tests/liveness_next.structuredslugs") {
        return f.with_file_name("liveness_next_int.slugsin");
    }
    f.with_extension("slugsin")
}

#[test]
fn structured_files_compile_like_slugs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/corpus/slugs");
    if !root.is_dir() {
        println!("note: corpus folder {} is missing; skipped", root.display());
        return;
    }
    let mut files = Vec::new();
    collect(&root, &mut files);
    files.sort();
    let mut failures = Vec::new();
    let (mut compared, mut clausewise) = (0, 0);
    for f in &files {
        let twin = twin_of(f);
        if !twin.is_file() {
            println!("note: no .slugsin beside {}", f.display());
            continue;
        }
        compared += 1;
        match compare(f, &twin) {
            Ok(true) => clausewise += 1,
            // slugs compiles line by line, in order, then appends the variable limits: the
            // clause lists should match one to one, not only their conjunctions.
            Ok(false) => failures.push(format!(
                "{}: equal section conjunctions, but not clause by clause",
                f.display()
            )),
            Err(e) => failures.push(format!("{}: {e}", f.display())),
        }
    }
    println!(
        "compared {compared} structured/slugsin pairs ({clausewise} equal clause by clause), {} failed",
        failures.len()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(compared > 0);
}
