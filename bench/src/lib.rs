//! Shared by the BROAD accuracy run and the criterion benchmark: one adapter
//! per filter (ours and the public implementations) behind one trait. The
//! metric itself is the product's (`gonio::analysis::accuracy`).

pub use gonio::analysis::accuracy::{broad_dir, broad_errors, load_trial, load_trials, Trial};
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

/// A one-hour two-board session written the way the recorder writes it
/// (one transaction of ~1 s chunks per second): 2 × 104 Hz raw samples of a
/// slow flexion, the 104 Hz joint angles, the 200 Hz encoder, and the board
/// set-ups a real session stores. Returns the session id and the number of
/// board samples.
pub async fn synthetic_hour(store: &gonio::records::store::Store) -> (i64, u64) {
    use gonio::records::store::chunk::{EncoderRecord, ImuRecord, JointRecord};
    use gonio::records::store::{Chunk, NewSession, Record, Stream};
    let new = NewSession {
        configuration: "P1".into(),
        method: "total".into(),
        algorithm: "gonio".into(),
        ..Default::default()
    };
    let id = store.create_session(&new).await.unwrap();
    let seconds = 3600;
    let mut board_samples = 0u64;
    let mut seqs = [0i64; 4];
    for s in 0..seconds {
        let mut chunks = Vec::new();
        for (k, stream) in Stream::BOARDS.into_iter().enumerate() {
            let recs: Vec<Record> = (0..104)
                .map(|i| {
                    let n = (s * 104 + i) as u32;
                    let t = f64::from(n) / 104.0 + k as f64 * 0.003;
                    let w = (t * 0.7).sin();
                    Record::Imu(ImuRecord {
                        t,
                        seq: n,
                        ticks: n.wrapping_mul(385),
                        flags: 7,
                        gyro: [(w * 3000.0) as i16, (w * 800.0) as i16, -12],
                        accel: [(w * 4000.0) as i16, 310, 7900],
                    })
                })
                .collect();
            board_samples += recs.len() as u64;
            seqs[k] += 1;
            chunks.push(Chunk { session_id: id, stream, seq: seqs[k], records: recs });
        }
        let joint: Vec<Record> = (0..104)
            .map(|i| {
                let t = f64::from(s * 104 + i) / 104.0;
                let a = 60.0 + 55.0 * (t * 0.7).sin();
                Record::Joint(JointRecord {
                    t,
                    angle_deg: a as f32,
                    euler_deg: [a as f32, 1.5, -2.0],
                    uncertainty_deg: Some(1.0),
                    flags: 3,
                })
            })
            .collect();
        seqs[2] += 1;
        chunks.push(Chunk { session_id: id, stream: Stream::Joint, seq: seqs[2], records: joint });
        let enc: Vec<Record> = (0..200)
            .map(|i| {
                let t = f64::from(s * 200 + i) / 200.0;
                let a = 60.0 + 55.0 * (t * 0.7).sin();
                Record::Encoder(EncoderRecord { t, time_us: (t * 1e6) as u32, position: (a / 360.0 * 4096.0) as u16 })
            })
            .collect();
        seqs[3] += 1;
        chunks.push(Chunk { session_id: id, stream: Stream::Encoder, seq: seqs[3], records: enc });
        store.write_chunks(&chunks).await.unwrap();
    }
    let config = serde_json::json!({
        "odr": 4, "accel_range": 0, "gyro_range": 0, "watermark": 2, "freq_fine": 3, "algorithm": "gonio",
        "params": [3.0, 80.0, 2.0, 0.5], "gyro_bias": [0.0, 0.0, 0.0],
        "accel_matrix": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "accel_offset": [0.0, 0.0, 0.0],
    });
    let devices = serde_json::json!({ "upper_arm": { "config": config }, "forearm": { "config": config } });
    store.set_session_setup(id, &devices.to_string(), None).await.unwrap();
    (id, board_samples)
}
