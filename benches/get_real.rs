//! Cost of fmi2GetReal through the C ABI (issue 15: <= 10 ns per value): one output per call
//! (what fmpy's simulate_fmu does for one recorded output), ten outputs per call (per value),
//! a continuous state, and fmi2SetReal of one input, each on an initialized Co-Simulation
//! instance after a step; then fmi3GetFloat64 of one and of ten outputs on an FMI 3.0
//! Co-Simulation instance in Step Mode. `scripts/bench.sh` runs this.
//!
//! Measured in CPU time of the benchmark thread (CLOCK_THREAD_CPUTIME_ID), not wall time: the
//! machine is shared, and a thread that waits for a core would otherwise count the other
//! processes' time as its own. Caches and the second hyper-thread are still shared.

use std::ffi::CString;
use std::hint::black_box;

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fmi::fmi2::binding::{fmi2CallbackFunctions, fmi2Component};
use quarter_car_air_suspension::fmi2::{
    fmi2DoStep, fmi2EnterInitializationMode, fmi2ExitInitializationMode, fmi2FreeInstance,
    fmi2GetReal, fmi2Instantiate, fmi2SetInteger, fmi2SetReal, fmi2SetupExperiment,
};
use quarter_car_air_suspension::fmi3::{
    fmi3DoStep, fmi3EnterInitializationMode, fmi3ExitInitializationMode, fmi3FreeInstance,
    fmi3GetFloat64, fmi3InstantiateCoSimulation,
};
use quarter_car_air_suspension::model_description::{GUID, vr};

struct Instance {
    c: fmi2Component,
    _callbacks: Box<fmi2CallbackFunctions>,
}

impl Instance {
    /// roadSource: 1 internal, 2 external.
    fn new(road_source: i32) -> Self {
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        });
        let name = CString::new("bench").unwrap();
        let guid = CString::new(GUID).unwrap();
        unsafe {
            let c = fmi2Instantiate(
                name.as_ptr(),
                1,
                guid.as_ptr(),
                c"".as_ptr(),
                &*callbacks,
                0,
                0,
            );
            assert!(!c.is_null());
            fmi2SetInteger(c, [vr::roadSource].as_ptr(), 1, [road_source].as_ptr());
            fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, 10.0);
            fmi2EnterInitializationMode(c);
            assert_eq!(fmi2ExitInitializationMode(c), 0);
            assert_eq!(fmi2DoStep(c, 0.0, 1e-3, 1), 0);
            Instance {
                c,
                _callbacks: callbacks,
            }
        }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) };
    }
}

/// CPU time of the calling thread, in nanoseconds.
struct ThreadCpuTime;

fn thread_cpu_ns() -> u64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid timespec to write; the clock exists on Linux.
    let status = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    assert_eq!(status, 0);
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

impl Measurement for ThreadCpuTime {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, start: u64) -> u64 {
        thread_cpu_ns() - start
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, value: &u64) -> f64 {
        *value as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &Nanoseconds
    }
}

/// Values in ns (CPU time); criterion prints "time: [low estimate high] ns".
struct Nanoseconds;

impl ValueFormatter for Nanoseconds {
    fn scale_values(&self, _typical: f64, _values: &mut [f64]) -> &'static str {
        "ns"
    }
    fn scale_throughputs(&self, _typical: f64, t: &Throughput, values: &mut [f64]) -> &'static str {
        if let Throughput::Elements(n) = t {
            for v in values {
                *v /= *n as f64;
            }
        }
        "ns/value"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

fn get_real(c: &mut Criterion<ThreadCpuTime>) {
    let inst = Instance::new(1);
    let mut group = c.benchmark_group("fmi2GetReal");
    let one = [vr::a_w];
    let mut out = [0.0; 10];
    group.bench_function("1 output", |b| {
        b.iter(|| unsafe {
            fmi2GetReal(black_box(inst.c), one.as_ptr(), 1, out.as_mut_ptr());
        })
    });
    let ten = [
        vr::z_s,
        vr::z_u,
        vr::a_s,
        vr::a_w,
        vr::F_t,
        vr::z_susp,
        vr::q,
        vr::a_wb,
        vr::DLC,
        vr::VDV,
    ];
    group.bench_function("10 outputs", |b| {
        b.iter(|| unsafe {
            fmi2GetReal(black_box(inst.c), ten.as_ptr(), 10, out.as_mut_ptr());
        })
    });
    let state = [vr::z_s];
    group.bench_function("1 state", |b| {
        b.iter(|| unsafe {
            fmi2GetReal(black_box(inst.c), state.as_ptr(), 1, out.as_mut_ptr());
        })
    });
    group.finish();
    let external = Instance::new(2);
    let mut group = c.benchmark_group("fmi2SetReal");
    group.bench_function("1 input", |b| {
        b.iter(|| unsafe {
            fmi2SetReal(
                black_box(external.c),
                [vr::q_in].as_ptr(),
                1,
                [black_box(0.001)].as_ptr(),
            );
        })
    });
    group.finish();
    let three = Instance3::new();
    let mut group = c.benchmark_group("fmi3GetFloat64");
    group.bench_function("1 output", |b| {
        b.iter(|| unsafe {
            fmi3GetFloat64(black_box(three.0), one.as_ptr(), 1, out.as_mut_ptr(), 1);
        })
    });
    group.bench_function("10 outputs", |b| {
        b.iter(|| unsafe {
            fmi3GetFloat64(black_box(three.0), ten.as_ptr(), 10, out.as_mut_ptr(), 10);
        })
    });
    group.finish();
}

/// An FMI 3.0 Co-Simulation instance in Step Mode after one step.
struct Instance3(*mut std::ffi::c_void);

impl Instance3 {
    fn new() -> Self {
        let name = CString::new("bench").unwrap();
        let guid = CString::new(GUID).unwrap();
        unsafe {
            let c = fmi3InstantiateCoSimulation(
                name.as_ptr(),
                guid.as_ptr(),
                c"".as_ptr(),
                0,
                0,
                0,
                0,
                std::ptr::null(),
                0,
                std::ptr::null_mut(),
                None,
                None,
            );
            assert!(!c.is_null());
            assert_eq!(fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 1, 10.0), 0);
            assert_eq!(fmi3ExitInitializationMode(c), 0);
            let (mut event, mut terminate, mut early, mut last) = (0, 0, 0, 0.0);
            assert_eq!(
                fmi3DoStep(
                    c,
                    0.0,
                    1e-3,
                    1,
                    &mut event,
                    &mut terminate,
                    &mut early,
                    &mut last
                ),
                0
            );
            Instance3(c)
        }
    }
}

impl Drop for Instance3 {
    fn drop(&mut self) {
        unsafe { fmi3FreeInstance(self.0) };
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = get_real
}
criterion_main!(benches);
