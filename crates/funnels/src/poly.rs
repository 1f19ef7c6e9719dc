//! Sparse multivariate polynomials with `f64` coefficients (enough for SOS certificates of
//! small systems: a handful of variables, degree ≤ 6).

use std::collections::BTreeMap;

/// A monomial: the exponent of each variable.
pub type Monomial = Vec<u8>;

/// A polynomial in `nvars` variables: a map from monomials to coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct Poly {
    nvars: usize,
    terms: BTreeMap<Monomial, f64>,
}

impl Poly {
    /// The zero polynomial.
    pub fn zero(nvars: usize) -> Self {
        Poly {
            nvars,
            terms: BTreeMap::new(),
        }
    }

    /// A constant.
    pub fn constant(nvars: usize, c: f64) -> Self {
        let mut p = Self::zero(nvars);
        p.add_term(vec![0; nvars], c);
        p
    }

    /// The variable `z_i`.
    pub fn var(nvars: usize, i: usize) -> Self {
        let mut m = vec![0; nvars];
        m[i] = 1;
        let mut p = Self::zero(nvars);
        p.add_term(m, 1.0);
        p
    }

    /// The linear form Σ_j a_j z_j.
    pub fn linear(a: &[f64]) -> Self {
        let n = a.len();
        let mut p = Self::zero(n);
        for (j, &aj) in a.iter().enumerate() {
            let mut m = vec![0; n];
            m[j] = 1;
            p.add_term(m, aj);
        }
        p
    }

    /// Number of variables.
    pub fn nvars(&self) -> usize {
        self.nvars
    }

    /// Add `c · z^m`.
    pub fn add_term(&mut self, m: Monomial, c: f64) {
        debug_assert_eq!(m.len(), self.nvars);
        if c == 0.0 {
            return;
        }
        let e = self.terms.entry(m).or_insert(0.0);
        *e += c;
    }

    /// The terms (monomial, coefficient).
    pub fn terms(&self) -> impl Iterator<Item = (&Monomial, f64)> {
        self.terms.iter().map(|(m, &c)| (m, c))
    }

    /// Coefficient of a monomial.
    pub fn coeff(&self, m: &[u8]) -> f64 {
        self.terms.get(m).copied().unwrap_or(0.0)
    }

    /// Total degree (0 for the zero polynomial).
    pub fn degree(&self) -> usize {
        self.terms
            .keys()
            .map(|m| m.iter().map(|&e| e as usize).sum())
            .max()
            .unwrap_or(0)
    }

    /// `self + other`.
    pub fn add(&self, other: &Poly) -> Poly {
        let mut r = self.clone();
        for (m, c) in other.terms() {
            r.add_term(m.clone(), c);
        }
        r
    }

    /// `self · k`.
    pub fn scale(&self, k: f64) -> Poly {
        let mut r = Poly::zero(self.nvars);
        for (m, c) in self.terms() {
            r.add_term(m.clone(), c * k);
        }
        r
    }

    /// `self · other`.
    pub fn mul(&self, other: &Poly) -> Poly {
        let mut r = Poly::zero(self.nvars);
        for (m1, c1) in self.terms() {
            for (m2, c2) in other.terms() {
                let m: Monomial = m1.iter().zip(m2).map(|(a, b)| a + b).collect();
                r.add_term(m, c1 * c2);
            }
        }
        r
    }

    /// `self^k`.
    pub fn pow(&self, k: u32) -> Poly {
        let mut r = Poly::constant(self.nvars, 1.0);
        for _ in 0..k {
            r = r.mul(self);
        }
        r
    }

    /// Substitute polynomial `args[i]` (all in the same variables) for variable `i`.
    pub fn compose(&self, args: &[Poly]) -> Poly {
        assert_eq!(args.len(), self.nvars);
        let nv = args.first().map_or(0, |a| a.nvars);
        let mut r = Poly::zero(nv);
        for (m, c) in self.terms() {
            let mut t = Poly::constant(nv, c);
            for (i, &e) in m.iter().enumerate() {
                if e > 0 {
                    t = t.mul(&args[i].pow(e as u32));
                }
            }
            r = r.add(&t);
        }
        r
    }

    /// Evaluate at `z`.
    pub fn eval(&self, z: &[f64]) -> f64 {
        self.terms()
            .map(|(m, c)| {
                c * m
                    .iter()
                    .zip(z)
                    .map(|(&e, &x)| x.powi(e as i32))
                    .product::<f64>()
            })
            .sum()
    }
}

/// All monomials in `nvars` variables of total degree ≤ `deg`, graded (by degree, then
/// lexicographic).
pub fn monomials_up_to(nvars: usize, deg: usize) -> Vec<Monomial> {
    let mut out = Vec::new();
    for d in 0..=deg {
        let mut cur = vec![0u8; nvars];
        rec(nvars, 0, d, &mut cur, &mut out);
    }
    out
}

fn rec(n: usize, i: usize, left: usize, cur: &mut Vec<u8>, out: &mut Vec<Monomial>) {
    if i + 1 == n {
        cur[i] = left as u8;
        out.push(cur.clone());
        return;
    }
    if n == 0 {
        if left == 0 {
            out.push(Vec::new());
        }
        return;
    }
    for e in (0..=left).rev() {
        cur[i] = e as u8;
        rec(n, i + 1, left - e, cur, out);
    }
    cur[i] = 0;
}

/// Number of monomials of degree ≤ 4 in three variables.
pub const Q3_LEN: usize = 35;

/// Monomial tables of [`Quartic3`]: the exponents of each coefficient (in the order of
/// [`monomials_up_to`]`(3, 4)`) and the index of the product of two monomials (`u8::MAX` when
/// the product's degree exceeds 4).
struct Q3Tables {
    monos: Vec<Monomial>,
    degree: [u8; Q3_LEN],
    product: [[u8; Q3_LEN]; Q3_LEN],
}

fn q3_tables() -> &'static Q3Tables {
    static T: std::sync::OnceLock<Q3Tables> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let monos = monomials_up_to(3, 4);
        let index = |m: &[u8]| monos.iter().position(|x| x.as_slice() == m);
        let mut degree = [0u8; Q3_LEN];
        let mut product = [[u8::MAX; Q3_LEN]; Q3_LEN];
        for (i, a) in monos.iter().enumerate() {
            degree[i] = a.iter().sum();
            for (j, b) in monos.iter().enumerate() {
                let m: Monomial = a.iter().zip(b).map(|(x, y)| x + y).collect();
                if let Some(k) = index(&m) {
                    product[i][j] = k as u8;
                }
            }
        }
        Q3Tables {
            monos,
            degree,
            product,
        }
    })
}

/// A dense polynomial in three variables of degree ≤ 4: the form the unicycle's funnel
/// condition takes (a quartic in the normalized error), fast enough to be rebuilt for every
/// grid cell of a funnel ([`crate::proof`]). Coefficients in the order of
/// [`monomials_up_to`]`(3, 4)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quartic3(pub [f64; Q3_LEN]);

impl Quartic3 {
    /// The zero polynomial.
    pub fn zero() -> Self {
        Quartic3([0.0; Q3_LEN])
    }
    /// A constant.
    pub fn constant(c: f64) -> Self {
        let mut p = Self::zero();
        p.0[0] = c;
        p
    }
    /// The linear form Σ a_j z_j.
    pub fn linear(a: [f64; 3]) -> Self {
        let mut p = Self::zero();
        // monomials_up_to orders degree 1 as z0, z1, z2 (exponent vectors in reverse lex order).
        p.0[1..4].copy_from_slice(&a);
        p
    }
    /// `self + other`.
    pub fn add(&self, other: &Quartic3) -> Quartic3 {
        let mut r = *self;
        for (a, b) in r.0.iter_mut().zip(&other.0) {
            *a += b;
        }
        r
    }
    /// `self · k`.
    pub fn scale(&self, k: f64) -> Quartic3 {
        let mut r = *self;
        for a in &mut r.0 {
            *a *= k;
        }
        r
    }
    /// `self · other`; panics (debug) or drops terms (release) of degree > 4, so callers
    /// multiply only factors whose degrees add up to at most 4.
    pub fn mul(&self, other: &Quartic3) -> Quartic3 {
        let t = q3_tables();
        let mut r = Quartic3::zero();
        for (i, &a) in self.0.iter().enumerate() {
            if a == 0.0 {
                continue;
            }
            for (j, &b) in other.0.iter().enumerate() {
                if b == 0.0 {
                    continue;
                }
                let k = t.product[i][j];
                debug_assert!(k != u8::MAX, "degree above 4");
                if k != u8::MAX {
                    r.0[k as usize] += a * b;
                }
            }
        }
        r
    }
    /// As a sparse [`Poly`].
    pub fn to_poly(&self) -> Poly {
        let t = q3_tables();
        let mut p = Poly::zero(3);
        for (m, &c) in t.monos.iter().zip(&self.0) {
            p.add_term(m.clone(), c);
        }
        p
    }
    /// From a sparse polynomial in three variables of degree ≤ 4.
    pub fn from_poly(p: &Poly) -> Option<Quartic3> {
        if p.nvars() != 3 {
            return None;
        }
        let t = q3_tables();
        let mut r = Quartic3::zero();
        for (m, c) in p.terms() {
            let i = t.monos.iter().position(|x| x == m)?;
            r.0[i] += c;
        }
        Some(r)
    }
    /// The exponents of each coefficient.
    pub fn monomials() -> &'static [Monomial] {
        &q3_tables().monos
    }
    /// The index of monomial `m` (degree ≤ 4).
    pub fn index_of(m: &[u8]) -> Option<usize> {
        q3_tables().monos.iter().position(|x| x.as_slice() == m)
    }
    /// Σ_α |c_α| ζ^{|α|}: a bound on |p(z)| for every |z| ≤ ζ (|z^α| ≤ |z|^{|α|}).
    pub fn abs_bound(&self, zeta: f64) -> f64 {
        let t = q3_tables();
        self.0
            .iter()
            .zip(&t.degree)
            .map(|(c, &d)| c.abs() * zeta.powi(d as i32))
            .sum()
    }
    /// Evaluate at `z`.
    pub fn eval(&self, z: [f64; 3]) -> f64 {
        let t = q3_tables();
        t.monos
            .iter()
            .zip(&self.0)
            .map(|(m, c)| {
                c * z[0].powi(m[0] as i32) * z[1].powi(m[1] as i32) * z[2].powi(m[2] as i32)
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_and_compose() {
        let x = Poly::var(2, 0);
        let y = Poly::var(2, 1);
        let p = x.add(&y).pow(2); // x² + 2xy + y²
        assert_eq!(p.coeff(&[1, 1]), 2.0);
        assert_eq!(p.degree(), 2);
        // substitute x -> 2t, y -> -t  (one variable t): (2t - t)² = t²
        let t = Poly::var(1, 0);
        let q = p.compose(&[t.scale(2.0), t.scale(-1.0)]);
        assert!((q.coeff(&[2]) - 1.0).abs() < 1e-15);
        assert!((p.eval(&[1.5, 0.5]) - 4.0).abs() < 1e-12);
        assert_eq!(monomials_up_to(3, 2).len(), 10);
        assert_eq!(monomials_up_to(3, 4).len(), 35);
    }

    /// The dense quartic agrees with the sparse polynomial on products and evaluation.
    #[test]
    fn quartic3_matches_poly() {
        let a = Quartic3::linear([0.5, -1.0, 2.0]);
        let b = Quartic3::linear([1.5, 0.25, -0.75]).add(&Quartic3::constant(0.3));
        let p = a.mul(&b).mul(&a).add(&Quartic3::constant(-2.0));
        let sa = Poly::linear(&[0.5, -1.0, 2.0]);
        let sb = Poly::linear(&[1.5, 0.25, -0.75]).add(&Poly::constant(3, 0.3));
        let sp = sa.mul(&sb).mul(&sa).add(&Poly::constant(3, -2.0));
        let z = [0.3, -0.7, 0.45];
        assert!((p.eval(z) - sp.eval(&z)).abs() < 1e-12);
        assert_eq!(Quartic3::from_poly(&sp).unwrap(), p);
        assert!((p.to_poly().eval(&z) - sp.eval(&z)).abs() < 1e-12);
        assert!(p.eval(z).abs() <= p.abs_bound(0.9));
    }
}
