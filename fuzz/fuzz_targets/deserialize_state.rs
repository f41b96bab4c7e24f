//! fmi2DeSerializeFMUstate on arbitrary bytes: must answer OK or fmi2Error, never crash; a state
//! it accepts must set and step.
//!
//! First byte = mode: mode % 3 = 0 raw bytes; 1 raw bytes with a valid CRC appended (so mutations
//! reach the field parser); 2 edits (offset, byte) applied to a valid serialized state, CRC
//! fixed. (mode / 3) % 2 picks the instance: Co-Simulation, or Model Exchange (which must refuse
//! the Co-Simulation state however it is edited, unless the edit makes it a valid ME state).
#![no_main]
#![feature(c_variadic)] // the silent logger is a C-variadic function (built with RUSTC_BOOTSTRAP=1)

#[path = "common.rs"]
mod common;

use std::sync::OnceLock;

use fmi::fmi2::binding::{fmi2FMUstate, fmi2Status_fmi2OK as OK};
use libfuzzer_sys::fuzz_target;
use quarter_car_air_suspension::fmi2::*;

fn valid_blob() -> &'static [u8] {
    static BLOB: OnceLock<Vec<u8>> = OnceLock::new();
    BLOB.get_or_init(|| unsafe {
        let cb = common::callbacks();
        let c = common::instantiate(&cb, false);
        // A small road (few harmonics, short grid) keeps each accepted state cheap to rebuild.
        let vr = [quarter_car_air_suspension::model_description::vr::roadHarmonics];
        fmi2SetInteger(c, vr.as_ptr(), 1, [100].as_ptr());
        fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, 2.0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        fmi2DoStep(c, 0.0, 0.1, 1);
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        fmi2GetFMUstate(c, &mut state);
        let mut size = 0usize;
        fmi2SerializedFMUstateSize(c, state, &mut size);
        let mut bytes = vec![0u8; size];
        fmi2SerializeFMUstate(c, state, bytes.as_mut_ptr().cast(), size);
        fmi2FreeFMUstate(c, &mut state);
        fmi2FreeInstance(c);
        bytes
    })
}

fn with_crc(mut body: Vec<u8>) -> Vec<u8> {
    let crc = crc32(&body);
    body.extend_from_slice(&crc.to_le_bytes());
    body
}

fn crc32(data: &[u8]) -> u32 {
    // Bitwise CRC-32 (IEEE), as zlib: small and independent of the FMU's crc32fast.
    let mut crc = 0xFFFF_FFFFu32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else { return };
    let bytes = match mode % 3 {
        0 => rest.to_vec(),
        1 => with_crc(rest.to_vec()),
        _ => {
            let valid = valid_blob();
            let mut body = valid[..valid.len() - 4].to_vec();
            for edit in rest.chunks_exact(3) {
                let at = usize::from(u16::from_le_bytes([edit[0], edit[1]])) % body.len();
                body[at] = edit[2];
            }
            if rest.len() % 3 == 1 {
                body.truncate(usize::from(rest[rest.len() - 1]) * body.len() / 255);
            }
            with_crc(body)
        }
    };
    unsafe {
        let cb = common::callbacks();
        // The valid blob is a Co-Simulation state: an ME instance must refuse it (its kind).
        let kind = u32::from((mode / 3) % 2 == 0);
        let c = common::instantiate_kind(&cb, true, kind);
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        if fmi2DeSerializeFMUstate(c, bytes.as_ptr().cast(), bytes.len(), &mut state) == OK {
            assert!(!state.is_null());
            fmi2SetFMUstate(c, state);
            let mut t = 0.0;
            fmi2GetRealStatus(c, 2, &mut t);
            fmi2DoStep(c, t, 0.01, 1);
            fmi2FreeFMUstate(c, &mut state);
        }
        fmi2FreeInstance(c);
    }
});
