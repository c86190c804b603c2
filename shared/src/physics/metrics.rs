//! Ride metrics of one simulated record.
//!
//! This module owns the reduction of a time-domain simulation to the numbers a design is scored
//! and constrained by: the seed's acceleration ratio (eq. 5), peak and RMS seat acceleration, the
//! ISO 2631-1 weighted values (a_w, VDV, MTVV, crest factor) and the two constraint maxima
//! (tyre deflection, suspension travel; seed eq. 7-8). Every function is a pure function of its
//! samples, so a metric is reproducible bit for bit and testable on its own; [`compute`] is the one
//! entry point the objective calls, and it weights the seat signal with a caller-supplied
//! [`WkFilter`] so the filter design is done once per sample rate, not once per evaluation.
//!
//! Conventions: signals are sampled at t = k dt, k = 0..=n; integrals use the trapezoid rule
//! except VDV, which uses the rectangle rule sum a_w^4 dt of the ISO form. Empty records give 0
//! for every metric (there is nothing to measure), never NaN.

use crate::physics::simd::F64s;
use crate::physics::wk::WkFilter;

/// ISO 2631-1 integration time of the running RMS behind MTVV (s).
pub const MTVV_TAU: f64 = 1.0;

/// The metrics of one record. Field names and order are a JSON contract.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Metrics {
    /// Seed eq. 5: integral |z3''| dt / integral |q''| dt (dimensionless); see [`accel_ratio`].
    pub accel_ratio: f64,
    /// max |z3''|, unweighted seat acceleration (m/s^2).
    pub peak_seat_accel: f64,
    /// RMS of z3'', unweighted (m/s^2).
    pub rms_seat_accel: f64,
    /// a_w: RMS of the Wk-weighted seat acceleration (m/s^2).
    pub wk_rms: f64,
    /// Vibration dose value of the weighted seat acceleration (m/s^1.75).
    pub vdv: f64,
    /// Maximum transient vibration value: max of the 1 s running RMS of a_w(t) (m/s^2).
    pub mtvv: f64,
    /// max |a_w(t)| / a_w, on the weighted signal (dimensionless).
    pub crest_factor: f64,
    /// max |q - z1|, tyre deflection (m); constraint <= 0.051 m.
    pub max_tyre_deflection: f64,
    /// max |z2 - z1|, suspension travel (m); constraint <= 0.125 m.
    pub max_suspension_travel: f64,
}

/// The sampled signals of one simulation, all at the same steps (equal lengths expected): a
/// lead-in of `lead` samples, then the record the metrics cover.
#[derive(Debug, Clone, Copy)]
pub struct Signals<'a> {
    /// Sample interval (s).
    pub dt: f64,
    /// Samples before the record: they only move the Wk filter.
    pub lead: usize,
    /// The Wk filter's section states before the first sample (zeros from rest).
    pub wk_state: [[f64; 2]; 4],
    /// Seat acceleration z3'' (m/s^2).
    pub seat_acc: &'a [f64],
    /// Road acceleration q'' (m/s^2).
    pub road_acc: &'a [f64],
    /// Tyre deflection q - z1 (m).
    pub tyre_deflection: &'a [f64],
    /// Suspension travel z2 - z1 (m).
    pub suspension_travel: &'a [f64],
}

/// Computes every metric of a record. `wk` must be built for fs = 1 / `sig.dt` (checked in
/// debug builds); the caller owns it so one filter serves many evaluations.
pub fn compute<'a>(sig: &Signals<'a>, wk: &WkFilter) -> Metrics {
    debug_assert!(
        (wk.fs() * sig.dt - 1.0).abs() < 1e-9,
        "metrics::compute: Wk filter built for fs = {} Hz, record has dt = {} s",
        wk.fs(),
        sig.dt
    );
    let l = sig.lead;
    let aw_all = wk.apply_from(sig.seat_acc, &sig.wk_state);
    let aw = &aw_all[l.min(aw_all.len())..];
    let rec = |x: &'a [f64]| &x[l.min(x.len())..];
    let seat = rec(sig.seat_acc);
    Metrics {
        accel_ratio: accel_ratio(seat, rec(sig.road_acc), sig.dt),
        peak_seat_accel: peak_abs(seat),
        rms_seat_accel: rms(seat),
        wk_rms: rms(aw),
        vdv: vdv(aw, sig.dt),
        mtvv: mtvv(aw, sig.dt, MTVV_TAU),
        crest_factor: crest_factor(aw),
        max_tyre_deflection: peak_abs(rec(sig.tyre_deflection)),
        max_suspension_travel: peak_abs(rec(sig.suspension_travel)),
    }
}

/// Every metric of a record computed while it is simulated, one sample at a time, with no
/// record kept: the fast path of the objective. The arithmetic, and the order of every sum, is
/// that of [`compute`] on the recorded signals, so the two give the same bits (a test checks it).
/// It is [`StreamingLanes`] with one lane, so the batched kernel and one design alone share
/// every line of the accumulation.
#[derive(Debug, Clone)]
pub struct Streaming<'a>(StreamingLanes<'a, 1>);

impl<'a> Streaming<'a> {
    /// An empty record at step `dt` weighted by `wk` (built for 1 / dt).
    pub fn new(wk: &'a WkFilter, dt: f64) -> Streaming<'a> {
        Streaming(StreamingLanes::new(wk, dt))
    }

    /// An empty record that will hold at most `samples` samples ([`StreamingLanes::for_record`]).
    pub fn for_record(wk: &'a WkFilter, dt: f64, samples: usize) -> Streaming<'a> {
        Streaming(StreamingLanes::for_record(wk, dt, samples))
    }

    /// The record begins after `lead` samples, which only move the Wk filter, whose sections
    /// start from `wk_state` ([`StreamingLanes::starting`]).
    pub fn starting(mut self, lead: usize, wk_state: &[[f64; 2]; 4]) -> Streaming<'a> {
        self.0 = self.0.starting(lead, &[*wk_state]);
        self
    }

    /// Adds one sample: seat acceleration, tyre deflection, suspension travel.
    #[inline]
    pub fn push(&mut self, seat: f64, tyre: f64, travel: f64) {
        self.0.push(F64s([seat]), F64s([tyre]), F64s([travel]));
    }

    /// The metrics; `road_trapz` is [`trapz_abs`] of the road acceleration over the same grid.
    pub fn finish(&self, road_trapz: f64) -> Metrics {
        self.0.finish(0, road_trapz)
    }
}

/// The streamed metrics of `L` records at once, one lane per record, all on the same grid: the
/// accumulator of the batched kernel ([`crate::physics::batch`]) and, with one lane, of [`Streaming`].
/// Each lane performs the operations of [`compute`] in its order, so every lane finishes with
/// the bits of the recorded path (a test checks it). The peaks are kept as a plain running
/// maximum (one vector instruction) and a NaN sample is detected afterwards from a running sum
/// of non-negative terms (|x| or x^2), which is NaN exactly when a sample was: together they
/// give the value of [`peak_abs`] (NaN once any sample is NaN, else the largest |x|).
#[derive(Debug, Clone)]
pub struct StreamingLanes<'a, const L: usize> {
    wk: &'a WkFilter,
    dt: f64,
    s: [[F64s<L>; 2]; 4],
    /// Samples still to come before the record (the lead-in): they only move the Wk filter.
    lead: usize,
    n: usize,
    prev_abs_seat: F64s<L>,
    trapz_seat: F64s<L>,
    sum_seat2: F64s<L>,
    peak_seat: F64s<L>,
    sum_aw4: F64s<L>,
    peak_aw: F64s<L>,
    peak_tyre: F64s<L>,
    peak_travel: F64s<L>,
    /// Sums of |tyre| and |travel|: NaN exactly when a sample was (the NaN check of the peaks).
    sum_abs_tyre: F64s<L>,
    sum_abs_travel: F64s<L>,
    /// MTVV: window length m, the last m + 1 prefix sums of a_w^2 (filled as the record grows,
    /// so nothing is written twice), the slot of the newest (n mod (m + 1), kept without a
    /// division per sample), the best window sum. Only P(0..=keep) are ever read back when the
    /// record's length is known (see [`Self::for_record`]); later ones are not stored.
    m: usize,
    keep: usize,
    ring: Vec<F64s<L>>,
    head: usize,
    prefix: F64s<L>,
    best_window: F64s<L>,
}

impl<'a, const L: usize> StreamingLanes<'a, L> {
    /// `L` empty records at step `dt` weighted by `wk` (built for 1 / dt), of any length.
    pub fn new(wk: &'a WkFilter, dt: f64) -> StreamingLanes<'a, L> {
        Self::with_keep(wk, dt, usize::MAX)
    }

    /// `L` empty records that will hold at most `samples` samples each. The running RMS of MTVV
    /// reads back the prefix sum P(n - m) at sample n, so a record of N samples reads only
    /// P(0..=N - m): nothing later is stored, and a record no longer than its window (the
    /// paper's 1 s bumps) keeps one prefix sum instead of a ring of 10001 per lane. Pushing more
    /// than `samples` samples is a bug (checked in debug builds).
    pub fn for_record(wk: &'a WkFilter, dt: f64, samples: usize) -> StreamingLanes<'a, L> {
        let m = ((MTVV_TAU / dt).round() as usize).max(1);
        Self::with_keep(wk, dt, samples.saturating_sub(m))
    }

    fn with_keep(wk: &'a WkFilter, dt: f64, keep: usize) -> StreamingLanes<'a, L> {
        let m = ((MTVV_TAU / dt).round() as usize).max(1);
        let z = F64s::splat(0.0);
        StreamingLanes {
            wk,
            dt,
            s: [[z; 2]; 4],
            lead: 0,
            n: 0,
            prev_abs_seat: z,
            trapz_seat: z,
            sum_seat2: z,
            peak_seat: z,
            sum_aw4: z,
            peak_aw: z,
            peak_tyre: z,
            peak_travel: z,
            sum_abs_tyre: z,
            sum_abs_travel: z,
            m,
            keep,
            // Slot 0 holds the empty prefix sum P(0) = 0.
            ring: {
                let mut r = Vec::with_capacity(m.min(keep) + 1);
                r.push(z);
                r
            },
            head: 0,
            prefix: z,
            best_window: z,
        }
    }

    /// The record begins after `lead` pushed samples (a lead-in: they move the Wk filter and
    /// nothing else), and lane l's Wk sections start from `wk_state[l]` (the first entry
    /// serves the lanes past the end of the slice, as the batch pads with its first design).
    pub fn starting(mut self, lead: usize, wk_state: &[[[f64; 2]; 4]]) -> StreamingLanes<'a, L> {
        self.lead = lead;
        if let Some(first) = wk_state.first() {
            for l in 0..L {
                let st = wk_state.get(l).unwrap_or(first);
                for (sec, v) in self.s.iter_mut().zip(st) {
                    sec[0].0[l] = v[0];
                    sec[1].0[l] = v[1];
                }
            }
        }
        self
    }

    /// One sample through the Wk sections: the weighted value.
    #[inline(always)]
    fn weight(&mut self, seat: F64s<L>) -> F64s<L> {
        let mut v = seat;
        for (sec, st) in self.wk.sections().iter().zip(self.s.iter_mut()) {
            let out = v * sec.b[0] + st[0];
            st[0] = v * sec.b[1] - out * sec.a[1] + st[1];
            st[1] = v * sec.b[2] - out * sec.a[2];
            v = out;
        }
        v
    }

    /// Adds one sample to every lane: seat acceleration, tyre deflection, suspension travel.
    #[inline(always)]
    pub fn push(&mut self, seat: F64s<L>, tyre: F64s<L>, travel: F64s<L>) {
        if self.lead > 0 {
            self.lead -= 1;
            self.weight(seat);
            return;
        }
        let abs = seat.abs();
        if self.n > 0 {
            self.trapz_seat += self.prev_abs_seat + abs;
        }
        self.prev_abs_seat = abs;
        self.sum_seat2 += seat * seat;
        self.peak_seat = self.peak_seat.keep_larger(abs);
        let (tyre, travel) = (tyre.abs(), travel.abs());
        self.peak_tyre = self.peak_tyre.keep_larger(tyre);
        self.peak_travel = self.peak_travel.keep_larger(travel);
        self.sum_abs_tyre += tyre;
        self.sum_abs_travel += travel;
        let v = self.weight(seat);
        let a2 = v * v;
        self.sum_aw4 += a2 * a2;
        self.peak_aw = self.peak_aw.keep_larger(v.abs());
        self.n += 1;
        self.prefix += a2;
        let len = self.m + 1;
        self.head += 1;
        if self.head == len {
            self.head = 0;
        }
        debug_assert!(
            self.keep == usize::MAX || self.n <= self.keep + self.m,
            "StreamingLanes: more samples than the record was made for"
        );
        if self.n <= self.keep {
            if self.head == self.ring.len() {
                self.ring.push(self.prefix);
            } else {
                self.ring[self.head] = self.prefix;
            }
        }
        if self.n >= self.m {
            // The ring holds m + 1 prefix sums, so P(n - m) sits in the slot after P(n).
            let lo_slot = if self.head + 1 == len {
                0
            } else {
                self.head + 1
            };
            self.best_window = self.best_window.max(self.prefix - self.ring[lo_slot]);
        }
    }

    /// The metrics of lane `l`; `road_trapz` is [`trapz_abs`] of the road acceleration over
    /// the same grid.
    pub fn finish(&self, l: usize, road_trapz: f64) -> Metrics {
        let peak = |p: &F64s<L>, check: &F64s<L>| {
            if check.0[l].is_nan() {
                f64::NAN
            } else {
                p.0[l]
            }
        };
        let n = self.n as f64;
        let num = 0.5 * self.trapz_seat.0[l] * self.dt;
        let accel_ratio = if road_trapz > 0.0 {
            num / road_trapz
        } else if num > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        let rms_of = |sum: f64| if self.n == 0 { 0.0 } else { (sum / n).sqrt() };
        // The prefix sum of a_w^2 is the sum of a_w^2 (the same additions in the same order).
        let wk_rms = rms_of(self.prefix.0[l]);
        let mtvv = if self.n <= self.m {
            wk_rms
        } else {
            (self.best_window.0[l].max(0.0) / self.m as f64).sqrt()
        };
        let peak_aw = peak(&self.peak_aw, &self.prefix);
        Metrics {
            accel_ratio,
            peak_seat_accel: peak(&self.peak_seat, &self.sum_seat2),
            rms_seat_accel: rms_of(self.sum_seat2.0[l]),
            wk_rms,
            vdv: (self.sum_aw4.0[l] * self.dt).powf(0.25),
            mtvv,
            crest_factor: if wk_rms > 0.0 { peak_aw / wk_rms } else { 0.0 },
            max_tyre_deflection: peak(&self.peak_tyre, &self.sum_abs_tyre),
            max_suspension_travel: peak(&self.peak_travel, &self.sum_abs_travel),
        }
    }
}

/// Trapezoid integral of |x| over samples spaced `dt` apart (unit of x times s). Fewer than two
/// samples span no time and give 0.
pub fn trapz_abs(x: &[f64], dt: f64) -> f64 {
    let sum: f64 = x.windows(2).map(|w| w[0].abs() + w[1].abs()).sum();
    0.5 * sum * dt
}

/// Seed eq. 5 as a ratio of integrals: integral |z3''| dt / integral |q''| dt, both by the
/// trapezoid rule (dimensionless).
///
/// The printed equation integrates the pointwise ratio |z3''| / |q''|, which is undefined
/// wherever q'' = 0 (every smooth road has such instants, and a bump road is flat most of the
/// time); the ratio of the integrals is the well-defined reading and is what is implemented. It is
/// linear in the seat signal and equals 1 for identical signals. If the road integral is 0 the
/// result is `f64::INFINITY` when the seat integral is positive and 0 when both are 0.
pub fn accel_ratio(seat_acc: &[f64], road_acc: &[f64], dt: f64) -> f64 {
    let num = trapz_abs(seat_acc, dt);
    let den = trapz_abs(road_acc, dt);
    if den > 0.0 {
        num / den
    } else if num > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

/// sqrt(mean x^2) over the samples (unit of x); 0 for an empty slice.
pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// max |x| (unit of x); 0 for an empty slice. A NaN sample makes the result NaN, so a blown-up
/// simulation cannot pass a constraint.
pub fn peak_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m: f64, v| {
        if v.is_nan() || m.is_nan() {
            f64::NAN
        } else {
            m.max(v.abs())
        }
    })
}

/// Vibration dose value (sum a_w^4 dt)^(1/4) of the weighted acceleration `aw` (m/s^2) sampled
/// every `dt` (s), in m/s^1.75: the rectangle-rule form of ISO 2631-1 (integral a_w^4 dt)^(1/4).
pub fn vdv(aw: &[f64], dt: f64) -> f64 {
    (aw.iter().map(|a| (a * a) * (a * a)).sum::<f64>() * dt).powf(0.25)
}

/// Maximum transient vibration value (m/s^2): the maximum over time of the running RMS
/// a_w(t0) = sqrt(1/tau integral_{t0 - tau}^{t0} a_w^2 dt) with linear (rectangular) integration
/// time `tau` (s; 1 s in ISO 2631-1, [`MTVV_TAU`]).
///
/// The window holds m = round(tau / dt) samples (at least 1) and slides one sample at a time
/// over prefix sums of a_w^2, so the cost is O(n) for any window. A record shorter than the window
/// gives the RMS of the whole record.
pub fn mtvv(aw: &[f64], dt: f64, tau: f64) -> f64 {
    let m = ((tau / dt).round() as usize).max(1);
    if aw.len() <= m {
        return rms(aw);
    }
    let mut prefix = Vec::with_capacity(aw.len() + 1);
    let mut acc = 0.0;
    prefix.push(0.0);
    for a in aw {
        acc += a * a;
        prefix.push(acc);
    }
    let best = prefix
        .iter()
        .zip(&prefix[m..])
        .map(|(lo, hi)| hi - lo)
        .fold(0.0, f64::max);
    (best.max(0.0) / m as f64).sqrt()
}

/// Crest factor max |a_w| / rms(a_w) of the weighted signal (dimensionless, ISO 2631-1); 0 for a
/// signal that is identically zero (or empty).
pub fn crest_factor(aw: &[f64]) -> f64 {
    let r = rms(aw);
    if r > 0.0 {
        peak_abs(aw) / r
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// `periods` whole periods of amp sin(2 pi f t), sampled at k dt for k = 0..n (the endpoint
    /// t = T excluded so every sample of a period is counted once).
    fn sine(amp: f64, f: f64, dt: f64, periods: usize) -> Vec<f64> {
        let n = (periods as f64 / f / dt).round() as usize;
        (0..n)
            .map(|k| amp * (2.0 * PI * f * k as f64 * dt).sin())
            .collect()
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-300)
    }

    #[test]
    fn check_values_of_the_simple_reductions() {
        let x = [3.0, -4.0, 0.0, 1.0];
        assert_eq!(peak_abs(&x), 4.0);
        assert!(close(rms(&x), (26.0f64 / 4.0).sqrt(), 1e-15));
        // Trapezoid of |x|: (3+4)/2 + (4+0)/2 + (0+1)/2 = 6, times dt.
        assert!(close(trapz_abs(&x, 0.5), 3.0, 1e-15));
        // VDV rectangle rule: (81 + 256 + 0 + 1) * dt.
        assert!(close(vdv(&x, 0.5), (338.0f64 * 0.5).powf(0.25), 1e-15));
        assert!(close(crest_factor(&x), 4.0 / rms(&x), 1e-15));
    }

    #[test]
    fn empty_and_zero_records_give_zero() {
        let e: [f64; 0] = [];
        assert_eq!(rms(&e), 0.0);
        assert_eq!(peak_abs(&e), 0.0);
        assert_eq!(trapz_abs(&e, 0.1), 0.0);
        assert_eq!(vdv(&e, 0.1), 0.0);
        assert_eq!(mtvv(&e, 0.1, 1.0), 0.0);
        assert_eq!(crest_factor(&[0.0; 5]), 0.0);
        assert_eq!(accel_ratio(&[0.0; 5], &[0.0; 5], 0.1), 0.0);
        assert_eq!(accel_ratio(&[1.0; 5], &[0.0; 5], 0.1), f64::INFINITY);
    }

    #[test]
    fn peak_propagates_nan() {
        assert!(peak_abs(&[1.0, f64::NAN, 2.0]).is_nan());
    }

    #[test]
    fn sine_vdv_and_crest_factor() {
        let (amp, f, dt, periods) = (2.0, 5.0, 1e-3, 40);
        let x = sine(amp, f, dt, periods);
        let t = periods as f64 / f;
        let r = rms(&x);
        assert!(close(r, amp / 2f64.sqrt(), 1e-12));
        let ratio = vdv(&x, dt) / (r * t.powf(0.25));
        assert!(close(ratio, 1.5f64.powf(0.25), 1e-12), "ratio {ratio}");
        assert!((ratio - 1.107).abs() < 5e-4);
        // 200 samples per period hit the peak exactly at k = 50.
        assert!(close(crest_factor(&x), 2f64.sqrt(), 1e-12));
    }

    #[test]
    fn mtvv_of_stationary_sine_is_its_rms() {
        // 2 Hz: every 1 s window holds two whole periods.
        let x = sine(1.5, 2.0, 1e-3, 20);
        let m = mtvv(&x, 1e-3, 1.0);
        assert!(close(m, rms(&x), 1e-9), "mtvv {m}, rms {}", rms(&x));
    }

    #[test]
    fn mtvv_picks_out_a_one_second_burst() {
        let dt = 1e-3;
        // 10 s of a small 4 Hz sine, with a 1 s burst of amplitude 3 from t = 4 s.
        let mut x = sine(0.1, 4.0, dt, 40);
        for (k, v) in x.iter_mut().enumerate().skip(4000).take(1000) {
            *v = 3.0 * (2.0 * PI * 4.0 * k as f64 * dt).sin();
        }
        let m = mtvv(&x, dt, 1.0);
        assert!(close(m, 3.0 / 2f64.sqrt(), 1e-9), "mtvv {m}");
        // The whole-record RMS dilutes the burst ~3x.
        assert!(rms(&x) < 0.33 * m);
    }

    #[test]
    fn mtvv_shorter_record_than_window_is_whole_rms() {
        let x = [1.0, -2.0, 2.0];
        assert_eq!(mtvv(&x, 0.1, 1.0), rms(&x));
    }

    #[test]
    fn mtvv_matches_naive_sliding_window() {
        let dt = 0.01;
        let x: Vec<f64> = (0..700)
            .map(|k| ((k * 37 % 23) as f64 - 11.0) * (k as f64 * 0.01).cos())
            .collect();
        let m = 100;
        let naive = (0..=x.len() - m)
            .map(|i| (x[i..i + m].iter().map(|v| v * v).sum::<f64>() / m as f64).sqrt())
            .fold(0.0, f64::max);
        assert!(close(mtvv(&x, dt, 1.0), naive, 1e-12));
    }

    #[test]
    fn accel_ratio_identity_and_linearity() {
        let road = sine(1.0, 3.0, 1e-3, 9);
        assert!(close(accel_ratio(&road, &road, 1e-3), 1.0, 1e-15));
        let seat: Vec<f64> = road.iter().map(|v| -0.25 * v).collect();
        assert!(close(accel_ratio(&seat, &road, 1e-3), 0.25, 1e-14));
        let seat2: Vec<f64> = seat.iter().map(|v| 3.0 * v).collect();
        assert!(close(accel_ratio(&seat2, &road, 1e-3), 0.75, 1e-14));
        // Independent of dt (it cancels).
        assert!(close(
            accel_ratio(&seat, &road, 0.5),
            accel_ratio(&seat, &road, 1e-3),
            1e-15
        ));
    }

    #[test]
    fn compute_matches_the_individual_functions() {
        let dt = 1e-3;
        let wk = WkFilter::new(1.0 / dt);
        let n = 5001;
        let t = |k: usize| k as f64 * dt;
        let road: Vec<f64> = (0..n)
            .map(|k| (2.0 * PI * 1.3 * t(k)).sin() * 4.0)
            .collect();
        let seat: Vec<f64> = (0..n)
            .map(|k| 0.3 * (2.0 * PI * 5.0 * t(k)).sin() + 0.1 * (2.0 * PI * 1.3 * t(k)).cos())
            .collect();
        let tyre: Vec<f64> = (0..n).map(|k| 0.01 * (t(k) * 7.0).sin()).collect();
        let susp: Vec<f64> = (0..n).map(|k| -0.05 * (t(k) * 2.0).cos()).collect();
        let sig = Signals {
            dt,
            lead: 0,
            wk_state: [[0.0; 2]; 4],
            seat_acc: &seat,
            road_acc: &road,
            tyre_deflection: &tyre,
            suspension_travel: &susp,
        };
        let m = compute(&sig, &wk);
        let aw = wk.apply(&seat);
        let expected = Metrics {
            accel_ratio: accel_ratio(&seat, &road, dt),
            peak_seat_accel: peak_abs(&seat),
            rms_seat_accel: rms(&seat),
            wk_rms: rms(&aw),
            vdv: vdv(&aw, dt),
            mtvv: mtvv(&aw, dt, 1.0),
            crest_factor: crest_factor(&aw),
            max_tyre_deflection: peak_abs(&tyre),
            max_suspension_travel: peak_abs(&susp),
        };
        assert_eq!(m, expected);
        // Sanity: the 5 Hz part is on Wk's plateau, so a_w is close to the unweighted RMS.
        assert!(m.wk_rms > 0.7 * m.rms_seat_accel && m.wk_rms < 1.1 * m.rms_seat_accel);
        assert!(close(m.max_suspension_travel, 0.05, 1e-12));
    }

    /// Streamed metrics equal the recorded ones bit for bit, with an unbounded ring and with a
    /// record of known length (which stores only the prefix sums it reads back), for records
    /// shorter than, as long as, and several times the MTVV window.
    #[test]
    fn streamed_metrics_equal_computed_ones_for_every_record_length() {
        let dt = 0.01; // m = 100 samples in the 1 s window
        let wk = WkFilter::new(1.0 / dt);
        for n in [1, 2, 99, 100, 101, 102, 199, 200, 201, 202, 350] {
            let seat: Vec<f64> = (0..n)
                .map(|k| (0.37 * k as f64).sin() + 0.2 * (1.9 * k as f64).cos())
                .collect();
            let tyre: Vec<f64> = seat.iter().map(|v| 0.01 * v).collect();
            let travel: Vec<f64> = seat.iter().map(|v| -0.03 * v * v).collect();
            let road = vec![1.0; n];
            let want = compute(
                &Signals {
                    dt,
                    lead: 0,
                    wk_state: [[0.0; 2]; 4],
                    seat_acc: &seat,
                    road_acc: &road,
                    tyre_deflection: &tyre,
                    suspension_travel: &travel,
                },
                &wk,
            );
            for mut acc in [Streaming::new(&wk, dt), Streaming::for_record(&wk, dt, n)] {
                for k in 0..n {
                    acc.push(seat[k], tyre[k], travel[k]);
                }
                let got = acc.finish(trapz_abs(&road, dt));
                assert_eq!(got, want, "{n} samples");
            }
        }
    }

    #[test]
    fn metrics_json_field_order_is_the_contract() -> Result<(), serde_json::Error> {
        let m = Metrics {
            accel_ratio: 1.0,
            peak_seat_accel: 2.0,
            rms_seat_accel: 3.0,
            wk_rms: 4.0,
            vdv: 5.0,
            mtvv: 6.0,
            crest_factor: 7.0,
            max_tyre_deflection: 8.0,
            max_suspension_travel: 9.0,
        };
        let s = serde_json::to_string(&m)?;
        assert_eq!(
            s,
            "{\"accel_ratio\":1.0,\"peak_seat_accel\":2.0,\"rms_seat_accel\":3.0,\"wk_rms\":4.0,\
             \"vdv\":5.0,\"mtvv\":6.0,\"crest_factor\":7.0,\"max_tyre_deflection\":8.0,\
             \"max_suspension_travel\":9.0}"
        );
        assert_eq!(serde_json::from_str::<Metrics>(&s)?, m);
        Ok(())
    }
}
