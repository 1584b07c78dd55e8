//! V4L2 controls set at open: `[camera.controls]` by the driver's control names, and the
//! driver flip. Names are matched after normalising both sides (lower case, every run of
//! other characters one `_`), so "White Balance, Automatic" is `white_balance_automatic`.
//!
//! Controls are enumerated with the plain `VIDIOC_QUERYCTRL` loop rather than the `v4l`
//! crate's `query_controls`, which panics on control types it does not know (vivid has
//! several) and on names that are not UTF-8.

use super::error::CameraError;
use std::collections::BTreeMap;
use std::{io, mem};
use tracing::{debug, info};
use v4l::control::{Control, Value};
use v4l::v4l_sys::{
    v4l2_queryctrl, V4L2_CID_HFLIP, V4L2_CID_VFLIP, V4L2_CTRL_FLAG_DISABLED,
    V4L2_CTRL_FLAG_INACTIVE, V4L2_CTRL_FLAG_NEXT_CTRL, V4L2_CTRL_FLAG_READ_ONLY,
};
use v4l::Device;

/// `enum v4l2_ctrl_type` values (ABI, stable since they were added).
mod kind {
    pub const INTEGER: u32 = 1;
    pub const BOOLEAN: u32 = 2;
    pub const MENU: u32 = 3;
    pub const BUTTON: u32 = 4;
    pub const INTEGER64: u32 = 5;
    pub const CTRL_CLASS: u32 = 6;
    pub const STRING: u32 = 7;
    pub const BITMASK: u32 = 8;
    pub const INTEGER_MENU: u32 = 9;
}

/// A V4L2 control name as `[camera.controls]` spells it: lower case, each run of
/// non-alphanumerics one `_`, none at either end ("Exposure Time, Absolute" →
/// `exposure_time_absolute`).
pub fn control_key(name: &str) -> String {
    let mut key = String::with_capacity(name.len());
    for c in name.chars() {
        if c.is_alphanumeric() {
            key.extend(c.to_lowercase());
        } else if !key.is_empty() && !key.ends_with('_') {
            key.push('_');
        }
    }
    if key.ends_with('_') {
        key.pop();
    }
    key
}

/// One control as the driver describes it.
#[derive(Debug, Clone)]
pub(super) struct DeviceControl {
    id: u32,
    name: String,
    key: String,
    kind: u32,
    minimum: i64,
    maximum: i64,
    flags: u32,
}

/// The device's enabled controls in the driver's order (class headings left out).
pub(super) fn query(device: &Device) -> io::Result<Vec<DeviceControl>> {
    let fd = device.handle().fd();
    let mut controls = Vec::new();
    // SAFETY: v4l2_queryctrl is a plain C struct; all zeroes is a valid value.
    let mut query: v4l2_queryctrl = unsafe { mem::zeroed() };
    query.id = V4L2_CTRL_FLAG_NEXT_CTRL;
    loop {
        // SAFETY: VIDIOC_QUERYCTRL reads and writes exactly one v4l2_queryctrl.
        let result = unsafe {
            v4l::v4l2::ioctl(
                fd,
                v4l::v4l2::vidioc::VIDIOC_QUERYCTRL,
                &mut query as *mut v4l2_queryctrl as *mut std::os::raw::c_void,
            )
        };
        match result {
            Ok(()) => {}
            // EINVAL past the last control (or from drivers without NEXT_CTRL).
            Err(error) if error.raw_os_error() == Some(libc::EINVAL) => break,
            Err(error) => return Err(error),
        }
        if query.type_ != kind::CTRL_CLASS && query.flags & V4L2_CTRL_FLAG_DISABLED == 0 {
            let end = query.name.iter().position(|&b| b == 0);
            let name = String::from_utf8_lossy(&query.name[..end.unwrap_or(query.name.len())]);
            controls.push(DeviceControl {
                id: query.id,
                key: control_key(&name),
                name: name.into_owned(),
                kind: query.type_,
                minimum: query.minimum.into(),
                maximum: query.maximum.into(),
                flags: query.flags,
            });
        }
        query.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
    }
    Ok(controls)
}

/// Sets `[camera.controls]`, in the driver's order so that a mode (`auto_exposure`) is set
/// before the values it unlocks (`exposure_time_absolute`).
pub(super) fn apply(
    device: &Device,
    device_name: &str,
    controls: &[DeviceControl],
    wanted: &BTreeMap<String, i64>,
) -> Result<(), CameraError> {
    let mut chosen = Vec::with_capacity(wanted.len());
    for (name, &value) in wanted {
        let key = control_key(name);
        let Some(index) = controls.iter().position(|c| c.key == key) else {
            return Err(CameraError::UnknownControl {
                device: device_name.to_owned(),
                name: name.clone(),
                available: available(controls),
            });
        };
        chosen.push((index, name.as_str(), value));
    }
    chosen.sort_by_key(|&(index, _, _)| index);
    for (index, name, value) in chosen {
        set(device, device_name, &controls[index], name, value)?;
    }
    Ok(())
}

/// Sets the horizontal and vertical flip controls. With `required` a missing one is an
/// error; without, missing ones are left alone (software flipping on a plain webcam).
pub(super) fn set_flip(
    device: &Device,
    device_name: &str,
    controls: &[DeviceControl],
    on: bool,
    required: bool,
) -> Result<(), CameraError> {
    for (id, missing) in [
        (V4L2_CID_HFLIP, "horizontal flip"),
        (V4L2_CID_VFLIP, "vertical flip"),
    ] {
        match controls.iter().find(|c| c.id == id) {
            Some(control) if required => {
                set(device, device_name, control, &control.key, on.into())?
            }
            // Only a reset so that driver and software flips never add up: best effort.
            Some(control) => {
                if let Err(error) = set(device, device_name, control, &control.key, on.into()) {
                    info!(device = device_name, %error, "could not reset the driver flip");
                }
            }
            None if required => {
                return Err(CameraError::FlipUnsupported {
                    device: device_name.to_owned(),
                    missing,
                })
            }
            None => debug!(device = device_name, "no {missing} control to reset"),
        }
    }
    Ok(())
}

fn set(
    device: &Device,
    device_name: &str,
    control: &DeviceControl,
    name: &str,
    value: i64,
) -> Result<(), CameraError> {
    let rejected = |reason: String| CameraError::ControlRejected {
        device: device_name.to_owned(),
        name: name.to_owned(),
        value,
        reason,
    };
    if control.flags & V4L2_CTRL_FLAG_READ_ONLY != 0 {
        return Err(rejected("it is read-only".into()));
    }
    let value_of_kind = match control.kind {
        kind::INTEGER | kind::MENU | kind::INTEGER_MENU | kind::INTEGER64 => Value::Integer(value),
        kind::BOOLEAN => Value::Boolean(value != 0),
        kind::BUTTON => return Err(rejected("it is a button".into())),
        kind::STRING => return Err(rejected("it is a string control".into())),
        kind::BITMASK => return Err(rejected("it is a bitmask".into())),
        other => return Err(rejected(format!("control type {other} is not supported"))),
    };
    // INTEGER64 reports no meaningful 32-bit range through VIDIOC_QUERYCTRL.
    if control.kind != kind::INTEGER64 && !(control.minimum..=control.maximum).contains(&value) {
        return Err(CameraError::ControlOutOfRange {
            device: device_name.to_owned(),
            name: name.to_owned(),
            value,
            minimum: control.minimum,
            maximum: control.maximum,
        });
    }
    device
        .set_control(Control {
            id: control.id,
            value: value_of_kind,
        })
        .map_err(|error| match control.flags & V4L2_CTRL_FLAG_INACTIVE {
            0 => rejected(error.to_string()),
            _ => rejected(format!(
                "{error}; it is inactive, so set the automatic mode that overrides it to manual"
            )),
        })?;
    info!(device = device_name, control = %control.name, value, "camera control set");
    Ok(())
}

fn available(controls: &[DeviceControl]) -> String {
    let keys: Vec<&str> = controls.iter().map(|c| c.key.as_str()).collect();
    match keys.is_empty() {
        true => "nothing (the driver lists no controls)".into(),
        false => keys.join(", "),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn control(id: u32, name: &str) -> DeviceControl {
        DeviceControl {
            id,
            name: name.into(),
            key: control_key(name),
            kind: kind::INTEGER,
            minimum: 0,
            maximum: 255,
            flags: 0,
        }
    }

    #[test]
    fn available_lists_normalised_names() {
        let controls = [
            control(1, "Brightness"),
            control(2, "White Balance, Automatic"),
        ];
        assert_eq!(available(&controls), "brightness, white_balance_automatic");
        assert!(available(&[]).starts_with("nothing"));
    }
}
