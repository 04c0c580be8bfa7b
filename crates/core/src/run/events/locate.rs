//! Locating an event: the step size that lands on the earliest event of a step, by Illinois
//! (modified regula falsi) on the event function of the retaken step.

use super::contacts::{detect, gap, is_active, Candidates, ContactSet, EventKind};
use super::integrator::Integrator;
use crate::error::Result;
use crate::model::{Eval, Model};
use crate::state::State;

/// Finds the step size that lands on the earliest event of `events` (Illinois on the event
/// function of the retaken step), leaves in `events` the events that happen there and in
/// (y1, ev1) the landing state, and returns the step size.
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
        // Bracket [lo, hi] with sign(g(lo)) = sign(g0), sign(g(hi)) opposite.
        let (mut lo, mut hi) = (0.0, h_hi);
        let (mut glo, mut ghi) = (g0, {
            it.step(set, y0, ev0, t, hi, y1, ev1)?;
            gap(model, y1, e, ev1)
        });
        let mut side = 0i8;
        for _ in 0..100 {
            if hi - lo <= 4.0 * f64::EPSILON * (t + hi).abs().max(hi) {
                break;
            }
            let mut x = (lo * ghi - hi * glo) / (ghi - glo);
            if !(x > lo && x < hi) {
                x = 0.5 * (lo + hi);
            }
            it.step(set, y0, ev0, t, x, y1, ev1)?;
            let gx = gap(model, y1, e, ev1);
            if gx == 0.0 {
                hi = x;
                break;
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
        // Land on the far side of the root, so the event has happened in the landing state.
        it.step(set, y0, ev0, t, hi, y1, ev1)?;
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
