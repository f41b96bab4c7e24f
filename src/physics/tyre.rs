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
}
