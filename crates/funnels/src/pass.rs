//! The passes that choose ρ at the knots of a funnel: backward (the largest funnel into an
//! outlet) and forward (the smallest funnel out of an inlet, problem (5)). Every knot interval
//! is proved for all of its times by one SOS program ([`crate::proof::Lyapunov::prove`]).

use crate::funnel::{CertError, SdpStats};
use crate::proof::{IntervalCertificate, Lyapunov};

/// A certified ρ: ρ at each knot and the certificate of each interval.
#[derive(Debug, Clone)]
pub struct Certified {
    /// ρ at the knots.
    pub rho: Vec<f64>,
    /// One certificate per interval.
    pub certificates: Vec<IntervalCertificate>,
}

/// What a pass needs.
pub struct Pass<'a> {
    /// The funnel's Lyapunov function and law.
    pub lyapunov: &'a Lyapunov,
    /// The knots (grid indices).
    pub knots: &'a [usize],
    /// Per grid point, the largest ρ geometry and saturation allow (backward pass; empty: none).
    pub caps: &'a [f64],
    /// Per grid point, the smallest ρ the forward pass may take (the entry window's need;
    /// shorter than the grid or empty: none further on).
    pub floor: &'a [f64],
    /// Relative tolerance of the search on ρ.
    pub rel_tol: f64,
    /// SDP counters.
    pub stats: SdpStats,
}

impl Pass<'_> {
    fn fail(&self, k: usize, reason: String) -> CertError {
        CertError {
            knot: k,
            t: self.knots[k] as f64 * self.lyapunov.dt(),
            reason,
        }
    }

    fn prove(&mut self, k: usize, rho: [f64; 2]) -> (f64, Option<IntervalCertificate>) {
        let (i0, i1) = (self.knots[k], self.knots[k + 1]);
        self.lyapunov.prove(i0, i1, rho, &mut self.stats)
    }

    /// The largest ρ_k ≤ the caps of interval k for which the interval is proved with
    /// ρ_{k+1} = r1, searched from `guess` (the previous interval's ratio, when there is one):
    /// up from a proved guess by ×1.25, or down from an unproved one by ×0.6 (or from the caps
    /// by ×0.35 without a guess), then regula falsi between the last proved and unproved levels.
    fn largest_left(
        &mut self,
        k: usize,
        r1: f64,
        guess: Option<f64>,
    ) -> Option<(f64, IntervalCertificate)> {
        let (i0, i1) = (self.knots[k], self.knots[k + 1]);
        let mut up = f64::INFINITY;
        for (j, &cap) in self.caps.iter().enumerate().take(i1).skip(i0) {
            let s = (j - i0) as f64 / (i1 - i0) as f64;
            up = up.min((cap - s * r1) / (1.0 - s));
        }
        if !up.is_finite() {
            up = 4.0 * r1;
        }
        if up.is_nan() || up <= 1e-12 * r1 {
            return None;
        }
        let start = guess.map_or(up, |g| g.min(up));
        let (g, c) = self.prove(k, [start, r1]);
        let mut found = None;
        let (mut hi, mut ghi, mut lo);
        if g >= 0.0 {
            // Proved: climb until a level fails or the caps are reached.
            let (mut l, mut gl, mut cl) = (start, g, c);
            loop {
                if l >= up {
                    return cl.map(|c| (l, c));
                }
                let next = (l * 1.25).min(up);
                let (g2, c2) = self.prove(k, [next, r1]);
                if g2 >= 0.0 && c2.is_some() {
                    (l, gl, cl) = (next, g2, c2);
                } else {
                    hi = next;
                    ghi = g2;
                    lo = l;
                    found = cl.map(|c| (gl, c));
                    break;
                }
            }
        } else {
            hi = start;
            ghi = g;
            lo = start;
            let factor = if guess.is_some() { 0.6 } else { 0.35 };
            for _ in 0..20 {
                lo *= factor;
                let (g, c) = self.prove(k, [lo, r1]);
                if g >= 0.0 {
                    found = c.map(|c| (g, c));
                    break;
                }
                hi = lo;
                ghi = g;
            }
        }
        let (mut glo, mut cert) = found?;
        // Illinois regula falsi on γ_valid(ρ_k), keeping a proved lower end.
        let mut side = 0;
        for _ in 0..8 {
            if hi - lo <= self.rel_tol * hi {
                break;
            }
            let mut r = if ghi.is_finite() {
                (lo * ghi - hi * glo) / (ghi - glo)
            } else {
                0.5 * (lo + hi)
            };
            if !(r > lo && r < hi) {
                r = 0.5 * (lo + hi);
            }
            let (g, c) = self.prove(k, [r, r1]);
            match c.filter(|_| g >= 0.0) {
                Some(c) => {
                    lo = r;
                    glo = g;
                    cert = c;
                    if side == -1 {
                        ghi *= 0.5;
                    }
                    side = -1;
                }
                None => {
                    hi = r;
                    ghi = g;
                    if side == 1 {
                        glo *= 0.5;
                    }
                    side = 1;
                }
            }
        }
        Some((lo, cert))
    }

    /// Backward pass from `rho_end` at the last knot: at each knot, from the last to the first,
    /// the largest ρ_k whose interval is proved (ρ_{k+1} is halved, and interval k+1 proved
    /// again, when no ρ_k works).
    pub fn backward(&mut self, rho_end: f64) -> Result<Certified, CertError> {
        let nk = self.knots.len();
        let mut rho = vec![0.0; nk];
        rho[nk - 1] = rho_end;
        let mut certs: Vec<Option<IntervalCertificate>> = vec![None; nk - 1];
        for k in (0..nk - 1).rev() {
            // The previous interval's ratio ρ_{k+1}/ρ_{k+2} as the first guess.
            let guess = (k + 2 < nk).then(|| rho[k + 1] * rho[k + 1] / rho[k + 2]);
            let mut found = self.largest_left(k, rho[k + 1], guess);
            let mut trial = rho[k + 1];
            let mut tries = 0;
            while found.is_none() && tries < 8 {
                tries += 1;
                trial *= 0.5;
                let next = if k + 2 < nk {
                    let (g, c) = self.prove(k + 1, [trial, rho[k + 2]]);
                    c.filter(|_| g >= 0.0).map(Some)
                } else {
                    Some(None)
                };
                if let Some(next) = next {
                    if let Some(l) = self.largest_left(k, trial, None) {
                        rho[k + 1] = trial;
                        if let Some(c) = next {
                            certs[k + 1] = Some(c);
                        }
                        found = Some(l);
                    }
                }
            }
            let (r0, c) = found.ok_or_else(|| {
                self.fail(
                    k,
                    "the decrease condition is not proved on the interval at any level".into(),
                )
            })?;
            rho[k] = r0;
            certs[k] = Some(c);
        }
        Ok(Certified {
            rho,
            certificates: certs
                .into_iter()
                .map(|c| c.expect("every interval proved"))
                .collect(),
        })
    }

    /// Forward pass from `rho0` at the first knot: at each knot a next level whose interval is
    /// proved, searched upward (×1.15) from 0.97 × the previous interval's ratio applied to this
    /// one (0.95 for the first), then three bisection steps below the first proved level (any
    /// proved level is sound; one slightly above the smallest costs a little volume).
    pub fn forward(&mut self, rho0: f64) -> Result<Certified, CertError> {
        let nk = self.knots.len();
        let mut rho = vec![rho0];
        let mut certs = Vec::with_capacity(nk - 1);
        let mut ratio: f64 = 0.95;
        for k in 0..nk - 1 {
            let r0 = rho[k];
            let (i0, i1) = (self.knots[k], self.knots[k + 1]);
            // ρ linear from r0 must stay above the floor on (i0, i1].
            let low = (i0 + 1..=i1)
                .filter_map(|j| self.floor.get(j).map(|&f| (j, f)))
                .map(|(j, f)| r0 + (f - r0) * (i1 - i0) as f64 / (j - i0) as f64)
                .fold(0.0, f64::max);
            let mut hi = (r0 * (0.97 * ratio).clamp(0.3, 3.0)).max(low);
            let mut steps = 0;
            let mut cert = loop {
                let (g, c) = self.prove(k, [r0, hi]);
                if let Some(c) = c.filter(|_| g >= 0.0) {
                    break c;
                }
                hi *= 1.15;
                steps += 1;
                if steps > 40 {
                    return Err(self.fail(
                        k,
                        "the decrease condition is not proved on the interval at any level".into(),
                    ));
                }
            };
            // Bisection below a level found by climbing (the guess itself is kept as it is).
            if steps > 0 {
                let mut lo = (hi / 1.15).max(low);
                for _ in 0..3 {
                    let mid = 0.5 * (lo + hi);
                    let (g, c) = self.prove(k, [r0, mid]);
                    match c.filter(|_| g >= 0.0) {
                        Some(c) => {
                            hi = mid;
                            cert = c;
                        }
                        None => lo = mid,
                    }
                }
            }
            ratio = hi / r0;
            rho.push(hi);
            certs.push(cert);
        }
        Ok(Certified {
            rho,
            certificates: certs,
        })
    }
}
