//! Shared by the BROAD accuracy run and the criterion benchmark: one adapter
//! per filter (ours and the public implementations) behind one trait. The
//! metric itself is the product's (`gonio::accuracy`).

pub use gonio::accuracy::{broad_dir, broad_errors, load_trial, load_trials, Trial};
use gonio_firmware::fusion::{Algorithm, AnyFilter, OrientationFilter};
use gonio_firmware::math::Quat;

/// One filter under test.
pub trait Estimator {
    fn name(&self) -> String;
    fn step(&mut self, gyr: [f32; 3], acc: [f32; 3], dt: f32) -> [f64; 4];
}

pub struct Ours(pub AnyFilter, pub &'static str);

impl Ours {
    pub fn new(a: Algorithm, params: [f32; 4]) -> Self {
        Ours(AnyFilter::new(a, params), a.name())
    }
}

impl Estimator for Ours {
    fn name(&self) -> String {
        format!("gonio {}", self.1)
    }
    #[inline]
    fn step(&mut self, gyr: [f32; 3], acc: [f32; 3], dt: f32) -> [f64; 4] {
        self.0.update(gyr, acc, dt);
        let Quat { w, x, y, z } = self.0.quaternion();
        [w as f64, x as f64, y as f64, z as f64]
    }
}

/// `ahrs` 0.8 Madgwick (fixed sample period, starts at identity).
pub struct AhrsMadgwick(pub ahrs::Madgwick<f32>);

impl AhrsMadgwick {
    pub fn new(rate: f64, beta: f32) -> Self {
        AhrsMadgwick(ahrs::Madgwick::new(1.0 / rate as f32, beta))
    }
}

impl Estimator for AhrsMadgwick {
    fn name(&self) -> String {
        "ahrs Madgwick".into()
    }
    #[inline]
    fn step(&mut self, gyr: [f32; 3], acc: [f32; 3], _dt: f32) -> [f64; 4] {
        use ahrs::Ahrs;
        let g = nalgebra::Vector3::new(gyr[0], gyr[1], gyr[2]);
        let a = nalgebra::Vector3::new(acc[0], acc[1], acc[2]);
        let q = match self.0.update_imu(&g, &a) {
            Ok(q) => *q,
            Err(_) => self.0.quat(),
        };
        [q.w as f64, q.i as f64, q.j as f64, q.k as f64]
    }
}

/// x-io Fusion (`imu-fusion` 0.2) with its example settings: gain 0.5,
/// 10° acceleration rejection, 5 s recovery, gyroscope offset correction.
pub struct XioFusion(pub imu_fusion::Fusion);

impl XioFusion {
    pub fn new(rate: f64) -> Self {
        let mut s = imu_fusion::FusionAhrsSettings::new();
        s.convention = imu_fusion::FusionConvention::NWU;
        s.gain = 0.5;
        s.gyr_range = 2000.0;
        s.acc_rejection = 10.0;
        s.mag_rejection = 10.0;
        s.recovery_trigger_period = (5.0 * rate) as i32;
        XioFusion(imu_fusion::Fusion::new(rate as u32, s))
    }
}

impl Estimator for XioFusion {
    fn name(&self) -> String {
        "imu-fusion (x-io Fusion)".into()
    }
    #[inline]
    fn step(&mut self, gyr: [f32; 3], acc: [f32; 3], dt: f32) -> [f64; 4] {
        let g = imu_fusion::FusionVector::new(gyr[0].to_degrees(), gyr[1].to_degrees(), gyr[2].to_degrees());
        let k = 1.0 / 9.806_65;
        let a = imu_fusion::FusionVector::new(acc[0] * k, acc[1] * k, acc[2] * k);
        self.0.update_no_mag_by_duration_seconds(g, a, dt);
        let q = self.0.quaternion();
        [q.w as f64, q.x as f64, q.y as f64, q.z as f64]
    }
}

/// `vqf-rs` 0.3 (faithful port of VQF, f64), default parameters, 6D.
pub struct Vqf(pub vqf_rs::VQF);

impl Vqf {
    pub fn new(rate: f64) -> Self {
        Vqf(vqf_rs::VQF::new(1.0 / rate, None, None, None))
    }
}

impl Estimator for Vqf {
    fn name(&self) -> String {
        "vqf-rs (VQF)".into()
    }
    #[inline]
    fn step(&mut self, gyr: [f32; 3], acc: [f32; 3], _dt: f32) -> [f64; 4] {
        self.0.update(
            [gyr[0] as f64, gyr[1] as f64, gyr[2] as f64],
            [acc[0] as f64, acc[1] as f64, acc[2] as f64],
            None,
        );
        let q = self.0.quat_6d();
        [q.0, q.1, q.2, q.3]
    }
}

/// Runs an estimator over a whole trial.
pub fn run(est: &mut dyn Estimator, trial: &Trial) -> Vec<[f64; 4]> {
    let mut out = Vec::with_capacity(trial.t.len());
    for i in 0..trial.t.len() {
        let dt = if i == 0 { (1.0 / trial.rate()) as f32 } else { (trial.t[i] - trial.t[i - 1]) as f32 };
        out.push(est.step(trial.gyr[i], trial.acc[i], dt));
    }
    out
}

/// Every estimator of the comparison, fresh for a trial at `rate`.
pub fn all_estimators(rate: f64) -> Vec<Box<dyn Estimator>> {
    let mut v: Vec<Box<dyn Estimator>> =
        Algorithm::ALL.into_iter().map(|a| Box::new(Ours::new(a, a.default_params())) as Box<dyn Estimator>).collect();
    v.push(Box::new(AhrsMadgwick::new(rate, 0.1)));
    v.push(Box::new(XioFusion::new(rate)));
    v.push(Box::new(Vqf::new(rate)));
    v
}
