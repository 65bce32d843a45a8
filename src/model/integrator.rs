//! Classical fixed-step 4th-order Runge–Kutta (docs/model.md: road inputs at t, t + dt/2, t + dt).

use super::dynamics::State;

/// One RK4 step of size `dt_s` from `x`, given `k1 = f(t, x)` already evaluated.
///
/// The caller passes k1 because it evaluates f at each new state anyway (for the samples),
/// which then serves as the next step's k1: four evaluations of f per step, not five.
/// `f_mid` evaluates f with the road at t + dt/2, `f_end` with the road at t + dt.
#[inline(always)]
pub fn rk4_step(
    x: &State,
    k1: &State,
    dt_s: f64,
    mut f_mid: impl FnMut(&State) -> State,
    mut f_end: impl FnMut(&State) -> State,
) -> State {
    let half = 0.5 * dt_s;
    let k2 = f_mid(&(x + k1 * half));
    let k3 = f_mid(&(x + k2 * half));
    let k4 = f_end(&(x + k3 * dt_s));
    x + (k1 + (k2 + k3) * 2.0 + k4) * (dt_s / 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A harmonic oscillator in the first two coordinates: RK4's global error is O(dt^4).
    #[test]
    fn fourth_order_on_an_oscillator() {
        let f = |x: &State| {
            let mut d = State::zeros();
            d[0] = x[1];
            d[1] = -x[0];
            d
        };
        let error = |dt: f64| {
            let mut x = State::zeros();
            x[0] = 1.0;
            let steps = (1.0 / dt).round() as usize;
            for _ in 0..steps {
                let k1 = f(&x);
                x = rk4_step(&x, &k1, dt, f, f);
            }
            (x[0] - 1f64.cos()).abs()
        };
        let ratio = error(0.01) / error(0.005);
        assert!((ratio - 16.0).abs() < 1.0, "error ratio {ratio}");
    }
}
