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
}
