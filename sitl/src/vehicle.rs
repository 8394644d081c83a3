//! Simulated multirotor along the wall normal and beyond: an autopilot-style position loop (P on
//! position, first-order velocity response, speed and acceleration limits), a constant push towards
//! the wall (like the arm's moment in the paper), turbulence, and a drifting EKF position estimate
//! (position targets are flown in the EKF's frame, as on a real autopilot).

use propsonar_time::Duration;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// What the autopilot's guidance is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Guidance {
    /// Hold this LOCAL_NED position (m).
    Position { target_ned_m: [f64; 3] },
    /// Fly this LOCAL_NED velocity (m/s).
    Velocity { velocity_ned_m_s: [f64; 3] },
}

/// Dynamics and noise parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleParams {
    /// Position loop gain (1/s). ArduPilot's PSC_POSXY_P default is 1.0.
    pub position_gain_per_s: f64,
    /// Time constant of the velocity response (s): a 1.5 kg quad with its attitude loop.
    pub velocity_time_constant_s: f64,
    /// Horizontal speed limit of the position loop (m/s).
    pub max_speed_m_s: f64,
    /// Acceleration limit (m/s^2).
    pub max_accel_m_s2: f64,
    /// Constant acceleration towards the wall not rejected by the velocity loop (m/s^2): leaves a
    /// steady position offset of push * tau / Kp (here 2 mm), like the paper's arm moment.
    pub push_accel_m_s2: f64,
    /// Heading of the wall normal the push acts along (rad, NED yaw).
    pub push_heading_rad: f64,
    /// White turbulence acceleration, standard deviation per axis at a 1 kHz step (m/s^2).
    pub turbulence_accel_m_s2: f64,
    /// Random-walk drift of the reported position (m/sqrt(s)).
    pub ekf_drift_m_sqrt_s: f64,
    /// White noise on the reported position (m).
    pub ekf_noise_m: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams {
            position_gain_per_s: 1.0,
            velocity_time_constant_s: 0.25,
            max_speed_m_s: 1.0,
            max_accel_m_s2: 2.0,
            push_accel_m_s2: 0.008,
            push_heading_rad: 0.0,
            turbulence_accel_m_s2: 0.05,
            ekf_drift_m_sqrt_s: 0.001,
            ekf_noise_m: 0.0005,
        }
    }
}

/// The vehicle: true state, guidance, EKF error.
#[derive(Debug, Clone)]
pub struct Vehicle {
    params: VehicleParams,
    position_ned_m: [f64; 3],
    velocity_ned_m_s: [f64; 3],
    yaw_rad: f64,
    guidance: Guidance,
    ekf_bias_m: [f64; 3],
    gust_ned_m_s2: [f64; 3],
    rng: ChaCha8Rng,
}

impl Vehicle {
    /// A hovering vehicle at `position_ned_m` facing `yaw_rad`, holding its position.
    pub fn new(params: VehicleParams, position_ned_m: [f64; 3], yaw_rad: f64, seed: u64) -> Self {
        Vehicle {
            params,
            position_ned_m,
            velocity_ned_m_s: [0.0; 3],
            yaw_rad,
            guidance: Guidance::Position { target_ned_m: position_ned_m },
            ekf_bias_m: [0.0; 3],
            gust_ned_m_s2: [0.0; 3],
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    pub fn position_ned_m(&self) -> [f64; 3] {
        self.position_ned_m
    }

    pub fn velocity_ned_m_s(&self) -> [f64; 3] {
        self.velocity_ned_m_s
    }

    pub fn yaw_rad(&self) -> f64 {
        self.yaw_rad
    }

    pub fn guidance(&self) -> Guidance {
        self.guidance
    }

    /// An extra acceleration on top of the constant push (a wind gust; fault injection), LOCAL_NED
    /// (m/s^2); zero to end it.
    pub fn set_gust(&mut self, gust_ned_m_s2: [f64; 3]) {
        self.gust_ned_m_s2 = gust_ned_m_s2;
    }

    /// Moves the estimated position by `delta_ned_m` from the true one (fault injection: an EKF
    /// reset or wander); the vehicle itself does not move.
    pub fn shift_estimate(&mut self, delta_ned_m: [f64; 3]) {
        for (b, d) in self.ekf_bias_m.iter_mut().zip(delta_ned_m) {
            *b += d;
        }
    }

    /// The offset of the estimated position from the true one (m).
    pub fn ekf_error_m(&self) -> [f64; 3] {
        self.ekf_bias_m
    }

    pub fn set_guidance(&mut self, guidance: Guidance) {
        self.guidance = guidance;
    }

    /// Hold the current position (mode change, failsafe, timeout).
    pub fn hold_here(&mut self) {
        self.guidance = Guidance::Position { target_ned_m: self.estimated_position_ned_m() };
    }

    /// Where the autopilot's EKF thinks the vehicle is (true + drift): position targets are in this
    /// frame, like on a real autopilot.
    pub fn estimated_position_ned_m(&self) -> [f64; 3] {
        let mut p = self.position_ned_m;
        for (x, b) in p.iter_mut().zip(self.ekf_bias_m) {
            *x += b;
        }
        p
    }

    /// Speed magnitude (m/s), for the motion-dependent noise.
    pub fn speed_m_s(&self) -> f64 {
        self.velocity_ned_m_s.iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    /// What the EKF reports (LOCAL_POSITION_NED): true position + drift + noise, true velocity + noise.
    pub fn reported_position(&mut self) -> ([f64; 3], [f64; 3]) {
        let mut p = self.position_ned_m;
        let mut v = self.velocity_ned_m_s;
        for i in 0..3 {
            p[i] += self.ekf_bias_m[i]
                + self.params.ekf_noise_m * self.rng.sample::<f64, _>(StandardNormal);
            v[i] += 0.002 * self.rng.sample::<f64, _>(StandardNormal);
        }
        (p, v)
    }

    /// Advances the dynamics by `dt`.
    pub fn step(&mut self, dt: Duration) {
        let dt_s = dt.as_secs_f64();
        let p = self.params;
        let mut v_cmd = match self.guidance {
            Guidance::Position { target_ned_m } => {
                let here = self.estimated_position_ned_m();
                let mut v = [0.0; 3];
                for i in 0..3 {
                    v[i] = p.position_gain_per_s * (target_ned_m[i] - here[i]);
                }
                v
            }
            Guidance::Velocity { velocity_ned_m_s } => velocity_ned_m_s,
        };
        let speed = v_cmd.iter().map(|v| v * v).sum::<f64>().sqrt();
        if speed > p.max_speed_m_s {
            v_cmd.iter_mut().for_each(|v| *v *= p.max_speed_m_s / speed);
        }
        let push = [
            p.push_accel_m_s2 * p.push_heading_rad.cos(),
            p.push_accel_m_s2 * p.push_heading_rad.sin(),
            0.0,
        ];
        let turbulence_scale = p.turbulence_accel_m_s2 * (1e-3 / dt_s).sqrt();
        for i in 0..3 {
            let a = ((v_cmd[i] - self.velocity_ned_m_s[i]) / p.velocity_time_constant_s)
                .clamp(-p.max_accel_m_s2, p.max_accel_m_s2)
                + push[i]
                + self.gust_ned_m_s2[i]
                + turbulence_scale * self.rng.sample::<f64, _>(StandardNormal);
            self.velocity_ned_m_s[i] += a * dt_s;
            self.position_ned_m[i] += self.velocity_ned_m_s[i] * dt_s;
            self.ekf_bias_m[i] +=
                p.ekf_drift_m_sqrt_s * dt_s.sqrt() * self.rng.sample::<f64, _>(StandardNormal);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> VehicleParams {
        VehicleParams {
            turbulence_accel_m_s2: 0.0,
            ekf_drift_m_sqrt_s: 0.0,
            ekf_noise_m: 0.0,
            ..Default::default()
        }
    }

    #[test]
    fn settles_on_a_position_target_with_the_push_offset() {
        let params = quiet();
        let mut v = Vehicle::new(params, [0.0, 0.0, -1.0], 0.0, 1);
        v.set_guidance(Guidance::Position { target_ned_m: [0.1, 0.0, -1.0] });
        for _ in 0..20_000 {
            v.step(Duration::from_millis(1));
        }
        let offset =
            params.push_accel_m_s2 * params.velocity_time_constant_s / params.position_gain_per_s;
        let n = v.position_ned_m()[0];
        assert!((n - (0.1 + offset)).abs() < 1e-4, "north {n}, expected offset {offset}");
    }

    #[test]
    fn position_step_response_is_first_order_like() {
        let mut v =
            Vehicle::new(VehicleParams { push_accel_m_s2: 0.0, ..quiet() }, [0.0; 3], 0.0, 1);
        v.set_guidance(Guidance::Position { target_ned_m: [0.08, 0.0, 0.0] });
        let mut t10 = None;
        let mut t90 = None;
        for i in 0..10_000 {
            v.step(Duration::from_millis(1));
            let n = v.position_ned_m()[0];
            let t = f64::from(i) * 1e-3;
            if n >= 0.008 && t10.is_none() {
                t10 = Some(t);
            }
            if n >= 0.072 && t90.is_none() {
                t90 = Some(t);
            }
        }
        let rise = t90.expect("rose") - t10.expect("started");
        // tau s^2 + s + Kp = 0 with tau = 0.25 s, Kp = 1 /s: a critically damped pair at
        // omega_n = 2 rad/s, whose 10-90 % rise time is 3.357 / omega_n = 1.68 s.
        assert!((1.6..1.76).contains(&rise), "rise {rise}");
    }
}
