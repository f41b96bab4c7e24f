//! Random sequences of FMI calls (Co-Simulation and Model Exchange) with random arguments
//! against up to three instances of either kind. Pointers
//! passed are always null or ones the FMU handed out (anything else is undefined behaviour for
//! any C API); everything else is arbitrary: states, values, references, step sizes, NaN.
#![no_main]
#![feature(c_variadic)] // the silent logger is a C-variadic function (built with RUSTC_BOOTSTRAP=1)

#[path = "common.rs"]
mod common;

use std::ffi::CString;

use fmi::fmi2::binding::{fmi2Component, fmi2FMUstate};
use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use quarter_car_air_suspension::fmi2::*;

const INTERESTING: [f64; 12] =
    [0.0, -0.0, 1.0, -1.0, 1e-9, 0.01, 1e9, f64::NAN, f64::INFINITY, -f64::INFINITY, f64::MAX, 1e-300];

fn real(u: &mut Unstructured) -> Result<f64> {
    Ok(if u.arbitrary::<bool>()? { INTERESTING[u.choose_index(INTERESTING.len())?] } else { u.arbitrary()? })
}

fn run(u: &mut Unstructured) -> Result<()> {
    let cb = common::callbacks();
    let mut instances: Vec<(fmi2Component, f64, Vec<fmi2FMUstate>)> = Vec::new();
    for _ in 0..u.int_in_range(1..=64)? {
        if instances.is_empty() || (instances.len() < 3 && u.ratio(1, 16)?) {
            let c = common::instantiate_kind(&cb, u.arbitrary()?, u.int_in_range(0..=1)?);
            if !c.is_null() {
                instances.push((c, 0.0, Vec::new()));
            }
            continue;
        }
        let i = u.choose_index(instances.len())?;
        let (c, t, states) = &mut instances[i];
        let c = *c;
        unsafe {
            match u.int_in_range(0..=27)? {
                0 => {
                    let stop = if u.arbitrary()? { 1.0 } else { real(u)? };
                    fmi2SetupExperiment(c, 0, 0.0, 0.0, i32::from(u.arbitrary::<bool>()?), stop);
                }
                1 => {
                    fmi2EnterInitializationMode(c);
                }
                2 => {
                    fmi2ExitInitializationMode(c);
                }
                3 | 4 | 5 => {
                    // Steps up to 0.2 s keep one run short; the point may be off the FMU's time.
                    let h = if u.arbitrary()? { u.int_in_range(1..=200)? as f64 * 1e-3 } else { real(u)?.clamp(-1.0, 0.2) };
                    let at = if u.ratio(7, 8)? { *t } else { real(u)? };
                    if fmi2DoStep(c, at, h, 1) == 0 {
                        *t = at + h;
                    }
                }
                6 => {
                    let vr = [u.int_in_range(0..=80u32)?];
                    fmi2SetReal(c, vr.as_ptr(), 1, [real(u)?].as_ptr());
                }
                7 => {
                    let vr = [u.int_in_range(0..=80u32)?];
                    fmi2SetInteger(c, vr.as_ptr(), 1, [u.int_in_range(-2..=10)?].as_ptr());
                }
                8 => {
                    let vr = [u.int_in_range(0..=80u32)?];
                    fmi2SetBoolean(c, vr.as_ptr(), 1, [u.int_in_range(0..=2)?].as_ptr());
                }
                9 => {
                    let n = u.int_in_range(0..=4usize)?;
                    let vrs: Vec<u32> = (0..n).map(|_| u.int_in_range(0..=80u32)).collect::<Result<_>>()?;
                    let mut out = vec![0.0; n];
                    fmi2GetReal(c, vrs.as_ptr(), n, out.as_mut_ptr());
                    let mut ints = vec![0; n];
                    fmi2GetInteger(c, vrs.as_ptr(), n, ints.as_mut_ptr());
                }
                10 => {
                    let mut s: fmi2FMUstate = std::ptr::null_mut();
                    if fmi2GetFMUstate(c, &mut s) == 0 {
                        states.push(s);
                    }
                }
                11 => {
                    if let Some(&s) = states.first() {
                        fmi2SetFMUstate(c, s);
                    }
                }
                12 => {
                    if let Some(mut s) = states.pop() {
                        fmi2FreeFMUstate(c, &mut s);
                    }
                }
                13 => {
                    if let Some(&s) = states.last() {
                        let mut size = 0;
                        if fmi2SerializedFMUstateSize(c, s, &mut size) == 0 {
                            let mut buf = vec![0u8; size];
                            fmi2SerializeFMUstate(c, s, buf.as_mut_ptr().cast(), size);
                            let mut restored: fmi2FMUstate = std::ptr::null_mut();
                            if fmi2DeSerializeFMUstate(c, buf.as_ptr().cast(), size, &mut restored) == 0 {
                                states.push(restored);
                            }
                        }
                    }
                }
                14 => {
                    fmi2Reset(c);
                    *t = 0.0;
                }
                15 => {
                    fmi2Terminate(c);
                }
                16 => {
                    let names = ["logAll", "logSolver", "logCalls", "nonsense", ""];
                    let name = CString::new(names[u.choose_index(names.len())?]).unwrap();
                    let list = [name.as_ptr()];
                    fmi2SetDebugLogging(c, i32::from(u.arbitrary::<bool>()?), usize::from(u.arbitrary::<bool>()?), list.as_ptr());
                }
                17 => {
                    let vr = [u.int_in_range(0..=80u32)?];
                    fmi2SetRealInputDerivatives(c, vr.as_ptr(), 1, [u.int_in_range(-1..=3)?].as_ptr(), [real(u)?].as_ptr());
                }
                18 => {
                    let mut v = 0.0;
                    fmi2GetRealStatus(c, u.int_in_range(0..=4)?, &mut v);
                    let mut b = 0;
                    fmi2GetBooleanStatus(c, u.int_in_range(0..=4)?, &mut b);
                    fmi2CancelStep(c);
                }
                // Model Exchange (errors on a Co-Simulation instance, which is part of the test).
                20 => {
                    fmi2SetTime(c, real(u)?);
                }
                21 => {
                    let n = if u.arbitrary()? { 17 } else { u.int_in_range(0..=20usize)? };
                    let x: Vec<f64> = (0..n).map(|_| real(u)).collect::<Result<_>>()?;
                    fmi2SetContinuousStates(c, x.as_ptr(), n);
                }
                22 => {
                    let n = if u.arbitrary()? { 17 } else { u.int_in_range(0..=20usize)? };
                    let mut dx = vec![0.0; n];
                    fmi2GetDerivatives(c, dx.as_mut_ptr(), n);
                    let mut x = vec![0.0; n];
                    fmi2GetContinuousStates(c, x.as_mut_ptr(), n);
                    fmi2GetNominalsOfContinuousStates(c, x.as_mut_ptr(), n);
                }
                23 => {
                    let n = u.int_in_range(0..=3usize)?;
                    let mut z = vec![0.0; n];
                    fmi2GetEventIndicators(c, z.as_mut_ptr(), n);
                }
                24 => {
                    fmi2EnterEventMode(c);
                    let mut info = fmi::fmi2::binding::fmi2EventInfo::default();
                    fmi2NewDiscreteStates(c, &mut info);
                }
                25 => {
                    fmi2EnterContinuousTimeMode(c);
                    let (mut enter, mut stop) = (0, 0);
                    fmi2CompletedIntegratorStep(c, 1, &mut enter, &mut stop);
                }
                26 => {
                    let unknown = [u.int_in_range(0..=90u32)?];
                    let known = [u.int_in_range(0..=90u32)?];
                    let mut out = [0.0];
                    fmi2GetDirectionalDerivative(c, unknown.as_ptr(), 1, known.as_ptr(), 1, [real(u)?].as_ptr(), out.as_mut_ptr());
                }
                _ => {
                    let (c, _, _) = instances.swap_remove(i);
                    fmi2FreeInstance(c); // its unfreed states go with it
                }
            }
        }
    }
    for (c, _, _) in instances {
        unsafe { fmi2FreeInstance(c) };
    }
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    let _ = run(&mut Unstructured::new(data));
});
