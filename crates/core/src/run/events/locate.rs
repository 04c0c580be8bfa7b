//! Locating an event: the step size that lands on the earliest event of a step, by Illinois
//! (modified regula falsi) on the event function. With DOP853 the root is found on the
//! step's dense output (its 7th-order interpolant, three more evaluations), and two retaken
//! steps land there (`land_dense`); the other methods retake the step at every iterate.

use super::contacts::{detect, gap, is_active, Candidates, ContactSet, EventKind};
use super::integrator::Integrator;
use crate::error::Result;
use crate::model::{Eval, Model};
use crate::state::State;

/// Finds the step size that lands on the earliest event of `events`, leaves in `events` the
/// events that happen there and in (y1, ev1) the landing state (a genuine step of the method
/// from y0), and returns the step size. On entry (y1, ev1) is the step of size `h` whose end
/// showed the events, and the integrator still holds its stages.
#[allow(clippy::too_many_arguments)]
pub(super) fn locate(
    it: &mut Integrator<'_>,
    model: &Model,
    cand: &Candidates,
    set: &ContactSet,
    y0: &State,
    ev0: &Eval,
    t: f64,
    h: f64,
    events: &mut Vec<(EventKind, f64)>,
    y1: &mut State,
    ev1: &mut Eval,
) -> Result<f64> {
    // The interpolant, when the method has one and its extra stages evaluate.
    let dense = it.dense.is_some() && it.build_dense(set, y0, y1, t, h).is_ok();
    let mut interp = Interp::new(y0.len(), &model.props);
    let mut h_hi = h;
    let mut restarted = false;
    let mut scratch_events = Vec::new();
    let mut scratch_start = Vec::new();
    loop {
        let &(e, _) = events
            .iter()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("non-empty");
        let g0 = gap(model, y0, e, ev0);
        // An active couple starts on the contact side even when its gap at its onset is a
        // round-off positive (see `detect`).
        let g0 = if is_active(set, e) { g0.min(0.0) } else { g0 };
        let hi = if dense {
            land_dense(
                it,
                &mut interp,
                model,
                set,
                (y0, ev0),
                t,
                (h_hi, h),
                e,
                g0,
                (y1, ev1),
            )?
        } else {
            let ghi = {
                it.step(set, y0, ev0, t, h_hi, y1, ev1)?;
                gap(model, y1, e, ev1)
            };
            let retaken = |x: f64| -> Result<f64> {
                it.step(set, y0, ev0, t, x, y1, ev1)?;
                Ok(gap(model, y1, e, ev1))
            };
            illinois((0.0, g0), (h_hi, ghi), t, retaken)?
        };
        // Land on the far side of the root, so the event has happened in the landing state
        // (`land_dense` leaves its landing step in y1).
        if !dense {
            it.step(set, y0, ev0, t, hi, y1, ev1)?;
        }
        detect(
            model,
            cand,
            set,
            y0,
            ev0,
            y1,
            ev1,
            true,
            &mut scratch_events,
            &mut scratch_start,
        );
        // Other events that also flipped within [0, hi]: if one is (numerically) at the same
        // time as e, it happens together with e; otherwise it is earlier and is located next.
        // After a restart that could not move the landing point (the bracket is at the
        // resolution of t), every flipped event happens there together: without this, two
        // events each "earlier" than the other at the same landing (pressure peaks of two
        // symmetric particles, V' at round-off level) restarted each other forever.
        let same_landing = restarted && hi >= h_hi;
        let mut earlier = false;
        scratch_events.retain(|&(f, _)| {
            if f == e || same_landing {
                return true;
            }
            let gf = gap(model, y1, f, ev1).abs();
            let scale = match f {
                EventKind::Peak(i) => 1e-9 * ev0.volume_rate[i as usize].abs().max(1e-30),
                _ => 1e-12 * model.props.radius.iter().cloned().fold(0.0, f64::max),
            };
            if gf <= scale {
                true
            } else {
                earlier = true;
                false
            }
        });
        if !earlier || hi <= 0.0 {
            if !scratch_events.iter().any(|&(f, _)| f == e) {
                scratch_events.push((e, 1.0));
            }
            events.clear();
            events.extend(scratch_events.iter().copied());
            return Ok(hi);
        }
        // Restart with the earlier events inside [0, hi].
        restarted = true;
        h_hi = hi;
        detect(
            model,
            cand,
            set,
            y0,
            ev0,
            y1,
            ev1,
            true,
            events,
            &mut scratch_start,
        );
        events.retain(|&(f, _)| f != e);
    }
}

/// Illinois on `g` over the bracket [lo, hi] (g(lo) on g0's side, g(hi) on the other), down
/// to the resolution of `t + x`: returns the end of the final bracket on the far side.
fn illinois(
    (mut lo, mut glo): (f64, f64),
    (mut hi, mut ghi): (f64, f64),
    t: f64,
    mut g: impl FnMut(f64) -> Result<f64>,
) -> Result<f64> {
    let mut side = 0i8;
    for _ in 0..100 {
        if hi - lo <= 4.0 * f64::EPSILON * (t + hi).abs().max(hi) {
            break;
        }
        let mut x = (lo * ghi - hi * glo) / (ghi - glo);
        if !(x > lo && x < hi) {
            x = 0.5 * (lo + hi);
        }
        let gx = g(x)?;
        if gx == 0.0 {
            return Ok(x);
        }
        if (gx > 0.0) == (glo > 0.0) {
            lo = x;
            glo = gx;
            if side == -1 {
                ghi *= 0.5;
            }
            side = -1;
        } else {
            hi = x;
            ghi = gx;
            if side == 1 {
                glo *= 0.5;
            }
            side = 1;
        }
    }
    Ok(hi)
}

/// A point of the dense output and its event function.
struct Interp {
    y: State,
    ev: Eval,
}

impl Interp {
    fn new(n: usize, props: &crate::state::Properties) -> Self {
        Interp {
            y: State::zeros(n),
            ev: Eval::new(props),
        }
    }

    /// Event `e`'s function at `t0 + x` on the interpolant of the step from `y0`: the gap
    /// from the positions, or the volume rate from the positions and momenta.
    fn gap(
        &mut self,
        it: &Integrator<'_>,
        model: &Model,
        set: &ContactSet,
        y0: &State,
        x: f64,
        e: EventKind,
    ) -> f64 {
        let dense = it.dense.as_ref().expect("built");
        dense.at(y0, x, &mut self.y);
        if matches!(e, EventKind::Peak(_)) {
            it.rhs.rates(set, &self.y, &mut self.ev);
        }
        gap(model, &self.y, e, &self.ev)
    }
}

/// The landing of event `e` (initial value `g0`) inside [0, h_hi] of the step of size `h`
/// whose interpolant the integrator holds. The root of the interpolated event function, to
/// the resolution of t, is within the interpolant's error (~ the step's local error) of the
/// root of the retaken step's; the retaken step there gives that difference, and Newton
/// corrections with the interpolant's slope (one, rarely more) land a retaken step just
/// past the root, as Illinois on retaken steps would, in two retaken steps instead of ~6.
/// Failing that, Illinois on retaken steps finishes. Returns the step size, with the
/// retaken step of that size in (y1, ev1).
#[allow(clippy::too_many_arguments)]
fn land_dense(
    it: &mut Integrator<'_>,
    interp: &mut Interp,
    model: &Model,
    set: &ContactSet,
    (y0, ev0): (&State, &Eval),
    t: f64,
    (h_hi, h): (f64, f64),
    e: EventKind,
    g0: f64,
    (y1, ev1): (&mut State, &mut Eval),
) -> Result<f64> {
    let past = |g: f64| g == 0.0 || (g > 0.0) != (g0 > 0.0);
    let g_hi = if h_hi == h {
        gap(model, y1, e, ev1)
    } else {
        interp.gap(it, model, set, y0, h_hi, e)
    };
    // The retaken steps' bracket: `lo` short of the event, `hi` past it (None: h_hi, not
    // retaken yet).
    let mut lo = (0.0, g0);
    let mut hi: Option<(f64, f64)> = None;
    if past(g_hi) {
        let mut x = {
            let it_ref: &Integrator<'_> = it;
            illinois((0.0, g0), (h_hi, g_hi), t, |x| {
                Ok(interp.gap(it_ref, model, set, y0, x, e))
            })?
        };
        it.step(set, y0, ev0, t, x, y1, ev1)?;
        let mut gx = gap(model, y1, e, ev1);
        let d = 1e-6 * h;
        let (a, b) = ((x - d).max(0.0), (x + d).min(h));
        let slope = {
            let it_ref: &Integrator<'_> = it;
            (interp.gap(it_ref, model, set, y0, b, e) - interp.gap(it_ref, model, set, y0, a, e))
                / (b - a)
        };
        for _ in 0..3 {
            if past(gx) {
                hi = Some((x, gx));
            } else {
                lo = (x, gx);
            }
            let next = x - gx / slope + 2.0 * f64::EPSILON * (t + x).abs();
            let bound = hi.map_or(h_hi, |b| b.0);
            if !(next > lo.0 && next <= bound) || next == x {
                break;
            }
            it.step(set, y0, ev0, t, next, y1, ev1)?;
            let g_next = gap(model, y1, e, ev1);
            // Past the root from short of it, or past it and converged (Newton's error
            // squares): landed.
            if past(g_next) && (!past(gx) || g_next.abs() <= 1e-3 * gx.abs()) {
                return Ok(next);
            }
            (x, gx) = (next, g_next);
        }
        if past(gx) {
            hi = Some((x, gx));
        } else {
            lo = (x, gx);
        }
    }
    let hi = match hi {
        Some(b) => b,
        None => {
            it.step(set, y0, ev0, t, h_hi, y1, ev1)?;
            (h_hi, gap(model, y1, e, ev1))
        }
    };
    let retaken = |x: f64| -> Result<f64> {
        it.step(set, y0, ev0, t, x, y1, ev1)?;
        Ok(gap(model, y1, e, ev1))
    };
    let x = illinois(lo, hi, t, retaken)?;
    it.step(set, y0, ev0, t, x, y1, ev1)?;
    Ok(x)
}
