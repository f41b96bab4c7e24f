//! Point-contact tyre: a linear spring-damper between axle and road (eq. 1 terms k_t, c_t).
//!
//! The dynamic force is `k_t (q - z_u) + c_t (dq - vz_u)` (compression positive). The static
//! load F_s = (m_s + m_u) g is carried in equilibrium; with lift-off enabled the *total*
//! force F_s + dynamic never becomes tensile: a tyre cannot pull the wheel onto the road.

#![forbid(unsafe_code)]

#[derive(Clone, Debug, PartialEq)]
pub struct Tyre {
    pub k_t: f64,
    pub c_t: f64,
    /// Static load F_s = (m_s + m_u) g, N.
    pub static_load: f64,
    pub lift_off: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TyreForce {
    /// Total force minus the static load, N (what DLC is made of, eq. 12).
    pub dynamic: f64,
    /// Whether the tyre touches the road.
    pub contact: bool,
}

impl Tyre {
    /// Force for a tyre deflection `q - z_u` (m) and its rate `dq - vz_u` (m/s).
    pub fn force(&self, deflection: f64, deflection_rate: f64) -> TyreForce {
        let dynamic = self.k_t * deflection + self.c_t * deflection_rate;
        if self.lift_off && self.static_load + dynamic <= 0.0 {
            TyreForce {
                dynamic: -self.static_load,
                contact: false,
            }
        } else {
            TyreForce {
                dynamic,
                contact: true,
            }
        }
    }
}

impl Tyre {
    /// The total tyre force `F_s + k_t (q - z_u) + c_t (dq - vz_u)` before the lift-off clamp:
    /// zero at lift-off and touch-down, so it is the contact event indicator of Model Exchange.
    /// Without lift-off the contact never changes, and the indicator is the constant `F_s`.
    #[inline]
    pub fn contact_indicator(&self, deflection: f64, deflection_rate: f64) -> f64 {
        if self.lift_off {
            self.static_load + self.k_t * deflection + self.c_t * deflection_rate
        } else {
            self.static_load
        }
    }

    /// Derivatives of the dynamic force of `force` (the result of [`Tyre::force`]) with respect
    /// to the deflection and its rate: `(k_t, c_t)` in contact, zero in the air (the force is
    /// then the constant `-F_s`).
    #[inline]
    pub fn slopes(&self, force: &TyreForce) -> (f64, f64) {
        if force.contact {
            (self.k_t, self.c_t)
        } else {
            (0.0, 0.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn total_force_is_never_tensile_with_lift_off() {
        let t = Tyre {
            k_t: 1.7933e6,
            c_t: 2414.0,
            static_load: 63_026.0,
            lift_off: true,
        };
        let off = t.force(-0.05, 0.0);
        assert!(!off.contact);
        assert_eq!(off.dynamic + t.static_load, 0.0);
        let on = t.force(0.01, -0.1);
        assert!(on.contact);
        assert!((on.dynamic - (1.7933e6 * 0.01 - 241.4)).abs() < 1e-9);
        let glued = Tyre {
            lift_off: false,
            ..t.clone()
        }
        .force(-0.05, 0.0);
        assert!(glued.contact && glued.dynamic + t.static_load < 0.0);
    }

    #[test]
    fn slopes_and_indicator_follow_the_force_law() {
        for lift_off in [true, false] {
            let t = Tyre {
                k_t: 1.7933e6,
                c_t: 2414.0,
                static_load: 63_026.0,
                lift_off,
            };
            for (d, r) in [(0.01, -0.1), (-0.05, 0.2), (-0.02, -3.0)] {
                let f = t.force(d, r);
                let (k, c) = t.slopes(&f);
                let h = 1e-7;
                let fd_d = (t.force(d + h, r).dynamic - t.force(d - h, r).dynamic) / (2.0 * h);
                let fd_r = (t.force(d, r + h).dynamic - t.force(d, r - h).dynamic) / (2.0 * h);
                assert!((k - fd_d).abs() <= 1e-6 * t.k_t, "{k} vs {fd_d}");
                assert!((c - fd_r).abs() <= 1e-6 * t.k_t, "{c} vs {fd_r}");
                let indicator = t.contact_indicator(d, r);
                if lift_off {
                    assert!(
                        (indicator - (t.static_load + f.dynamic)).abs() <= 1e-9 * 1e5 || !f.contact
                    );
                    assert_eq!(indicator > 0.0, f.contact);
                } else {
                    assert_eq!(indicator, t.static_load);
                }
            }
        }
    }
}
