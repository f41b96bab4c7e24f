//! FMI 3.0: random sequences of fmi3* calls (Co-Simulation with and without Event Mode, Model
//! Exchange) with random arguments against up to three instances, and random bytes into
//! fmi3DeserializeFMUState. Pointers passed are always null or ones the FMU handed out
//! (anything else is undefined behaviour for any C API); everything else is arbitrary: states,
//! values, references, counts, step sizes, NaN, Boolean bytes other than 0 and 1.
#![no_main]

use std::ffi::{c_char, c_void};

use fmi::fmi3::binding::{fmi3FMUState, fmi3Instance, fmi3InstanceEnvironment, fmi3Status};
use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use quarter_car_air_suspension::fmi3::*;
use quarter_car_air_suspension::model_description::GUID;

const INTERESTING: [f64; 12] =
    [0.0, -0.0, 1.0, -1.0, 1e-9, 0.01, 1e9, f64::NAN, f64::INFINITY, -f64::INFINITY, f64::MAX, 1e-300];

unsafe extern "C" fn silent(_: fmi3InstanceEnvironment, _: fmi3Status, _: *const c_char, _: *const c_char) {}

fn real(u: &mut Unstructured) -> Result<f64> {
    Ok(if u.arbitrary::<bool>()? { INTERESTING[u.choose_index(INTERESTING.len())?] } else { u.arbitrary()? })
}

/// Value references around the real ones (0..=89, 1000..=1002) and beyond.
fn vr(u: &mut Unstructured) -> Result<u32> {
    Ok(if u.ratio(1, 8)? { u.int_in_range(998..=1004)? } else { u.int_in_range(0..=95)? })
}

fn instantiate(u: &mut Unstructured) -> Result<fmi3Instance> {
    let token = std::ffi::CString::new(GUID).unwrap();
    let name = c"fuzz".as_ptr();
    let logging = u.arbitrary::<u8>()? % 3;
    Ok(unsafe {
        if u.arbitrary()? {
            fmi3InstantiateModelExchange(name, token.as_ptr(), c"/tmp/".as_ptr(), 0, logging, std::ptr::null_mut(), Some(silent))
        } else {
            fmi3InstantiateCoSimulation(
                name,
                token.as_ptr(),
                c"/tmp/".as_ptr(),
                0,
                logging,
                u.arbitrary::<u8>()? % 3,
                0,
                std::ptr::null(),
                0,
                std::ptr::null_mut::<c_void>(),
                Some(silent),
                None,
            )
        }
    })
}

fn run(u: &mut Unstructured) -> Result<()> {
    let mut instances: Vec<(fmi3Instance, f64, Vec<fmi3FMUState>)> = Vec::new();
    for _ in 0..u.int_in_range(1..=64)? {
        if instances.is_empty() || (instances.len() < 3 && u.ratio(1, 16)?) {
            let c = instantiate(u)?;
            if !c.is_null() {
                instances.push((c, 0.0, Vec::new()));
            }
            continue;
        }
        let i = u.choose_index(instances.len())?;
        let (c, t, states) = &mut instances[i];
        let c = *c;
        let (mut b1, mut b2, mut b3, mut b4, mut b5, mut f) = (0u8, 0u8, 0u8, 0u8, 0u8, 0.0);
        unsafe {
            match u.int_in_range(0..=24)? {
                0 => {
                    let stop = if u.arbitrary()? { 1.0 } else { real(u)? };
                    fmi3EnterInitializationMode(c, 0, 0.0, 0.0, u.arbitrary::<u8>()? % 3, stop);
                }
                1 => {
                    fmi3ExitInitializationMode(c);
                }
                2..=4 => {
                    let h = if u.arbitrary()? { u.int_in_range(1..=200)? as f64 * 1e-3 } else { real(u)?.clamp(-1.0, 0.2) };
                    let at = if u.ratio(7, 8)? { *t } else { real(u)? };
                    if fmi3DoStep(c, at, h, 1, &mut b1, &mut b2, &mut b3, &mut f) == 0 {
                        *t = f;
                    }
                }
                5 => {
                    let n = u.int_in_range(0..=3usize)?;
                    let vrs: Vec<u32> = (0..n).map(|_| vr(u)).collect::<Result<_>>()?;
                    let values: Vec<f64> = (0..n).map(|_| real(u)).collect::<Result<_>>()?;
                    fmi3SetFloat64(c, vrs.as_ptr(), n, values.as_ptr(), u.int_in_range(n.saturating_sub(1)..=n)?);
                }
                6 => {
                    let v = [vr(u)?];
                    fmi3SetInt32(c, v.as_ptr(), 1, [u.int_in_range(-2..=10)?].as_ptr(), 1);
                    fmi3SetInt64(c, v.as_ptr(), 1, [u.int_in_range(-2..=10)?].as_ptr(), 1);
                }
                7 => {
                    let v = [vr(u)?];
                    fmi3SetBoolean(c, v.as_ptr(), 1, [u.arbitrary::<u8>()?].as_ptr(), 1);
                }
                8 => {
                    let n = u.int_in_range(0..=4usize)?;
                    let vrs: Vec<u32> = (0..n).map(|_| vr(u)).collect::<Result<_>>()?;
                    let mut out = vec![0.0; n];
                    fmi3GetFloat64(c, vrs.as_ptr(), n, out.as_mut_ptr(), n);
                    let mut ints = vec![0i32; n];
                    fmi3GetInt32(c, vrs.as_ptr(), n, ints.as_mut_ptr(), n);
                    let mut bools = vec![0u8; n];
                    fmi3GetBoolean(c, vrs.as_ptr(), n, bools.as_mut_ptr(), n);
                }
                9 => {
                    let mut s: fmi3FMUState = std::ptr::null_mut();
                    if fmi3GetFMUState(c, &mut s) == 0 {
                        states.push(s);
                    }
                }
                10 => {
                    if !states.is_empty() {
                        let s = states[u.choose_index(states.len())?];
                        fmi3SetFMUState(c, s);
                    }
                }
                11 => {
                    if !states.is_empty() {
                        let k = u.choose_index(states.len())?;
                        let mut s = states.swap_remove(k);
                        fmi3FreeFMUState(c, &mut s);
                    }
                }
                12 => {
                    // Serialize a state, maybe corrupt it, deserialize it.
                    if !states.is_empty() {
                        let s = states[u.choose_index(states.len())?];
                        let mut size = 0usize;
                        if fmi3SerializedFMUStateSize(c, s, &mut size) == 0 {
                            let mut buffer = vec![0u8; size];
                            fmi3SerializeFMUState(c, s, buffer.as_mut_ptr(), size);
                            if u.arbitrary()? && !buffer.is_empty() {
                                let at = u.choose_index(buffer.len())?;
                                buffer[at] ^= u.arbitrary::<u8>()?;
                            }
                            let mut out: fmi3FMUState = std::ptr::null_mut();
                            if fmi3DeserializeFMUState(c, buffer.as_ptr(), buffer.len(), &mut out) == 0 {
                                states.push(out);
                            }
                        }
                    }
                }
                13 => {
                    let bytes: Vec<u8> = u.arbitrary()?;
                    let mut out: fmi3FMUState = std::ptr::null_mut();
                    if fmi3DeserializeFMUState(c, bytes.as_ptr(), bytes.len(), &mut out) == 0 {
                        states.push(out);
                    }
                }
                14 => {
                    fmi3UpdateDiscreteStates(c, &mut b1, &mut b2, &mut b3, &mut b4, &mut b5, &mut f);
                }
                15 => {
                    fmi3EnterContinuousTimeMode(c);
                    fmi3EnterStepMode(c);
                }
                16 => {
                    fmi3EnterEventMode(c);
                }
                17 => {
                    fmi3SetTime(c, if u.ratio(3, 4)? { *t + u.int_in_range(0..=100)? as f64 * 1e-3 } else { real(u)? });
                }
                18 => {
                    let n = u.int_in_range(15..=18usize)?;
                    let mut x = vec![0.0; n];
                    fmi3GetContinuousStates(c, x.as_mut_ptr(), n);
                    if u.arbitrary()? && !x.is_empty() {
                        let k = u.choose_index(n)?;
                        x[k] = real(u)?;
                    }
                    fmi3SetContinuousStates(c, x.as_ptr(), n);
                }
                19 => {
                    let n = u.int_in_range(15..=18usize)?;
                    let mut dx = vec![0.0; n];
                    fmi3GetContinuousStateDerivatives(c, dx.as_mut_ptr(), n);
                    let mut z = vec![0.0; u.int_in_range(0..=3usize)?];
                    fmi3GetEventIndicators(c, z.as_mut_ptr(), z.len());
                    fmi3CompletedIntegratorStep(c, 1, &mut b1, &mut b2);
                }
                20 => {
                    let n = u.int_in_range(0..=3usize)?;
                    let unknowns: Vec<u32> = (0..n).map(|_| vr(u)).collect::<Result<_>>()?;
                    let m = u.int_in_range(0..=3usize)?;
                    let knowns: Vec<u32> = (0..m).map(|_| vr(u)).collect::<Result<_>>()?;
                    let seed: Vec<f64> = (0..m.max(n)).map(|_| real(u)).collect::<Result<_>>()?;
                    let mut out = vec![0.0; m.max(n)];
                    if u.arbitrary()? {
                        fmi3GetDirectionalDerivative(c, unknowns.as_ptr(), n, knowns.as_ptr(), m, seed.as_ptr(), m, out.as_mut_ptr(), n);
                    } else {
                        fmi3GetAdjointDerivative(c, unknowns.as_ptr(), n, knowns.as_ptr(), m, seed.as_ptr(), n, out.as_mut_ptr(), m);
                    }
                }
                21 => {
                    fmi3Terminate(c);
                }
                22 => {
                    if fmi3Reset(c) == 0 {
                        *t = 0.0;
                    }
                }
                23 => {
                    let names = [c"logAll".as_ptr(), c"logCalls".as_ptr(), c"nonsense".as_ptr()];
                    let k = u.int_in_range(0..=3usize)?;
                    fmi3SetDebugLogging(c, u.arbitrary::<u8>()? % 3, k, names.as_ptr());
                }
                _ => {
                    // Free the instance with its states (the FMU frees states left behind).
                    fmi3FreeInstance(c);
                    instances.swap_remove(i);
                }
            }
        }
    }
    for (c, _, mut states) in instances {
        unsafe {
            for s in states.iter_mut() {
                fmi3FreeFMUState(c, s);
            }
            fmi3FreeInstance(c);
        }
    }
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    let _ = run(&mut Unstructured::new(data));
});
