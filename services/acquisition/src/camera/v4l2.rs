//! The thin V4L2 shell: open a capture node, negotiate the format, map its buffers, stream, and
//! hand each dequeued buffer to the caller in place (the caller copies it once, into the
//! iceoryx2 loan). Every decision about what a buffer means is in [`super::format`].
//!
//! The ioctls are the kernel ABI written out in [`super::sys`] over `libc`, not a V4L2 crate. The
//! comparison (the brief: it must build on a fresh machine with no extra system packages):
//! * `v4l` 0.14 generates its bindings with bindgen (`v4l2-sys-mit`): it needs libclang and the
//!   kernel headers at build time, which a fresh machine lacks.
//! * `v4l2r` 0.0.8 runs bindgen in its build script unconditionally; its `arch64` feature only
//!   changes bindgen's target, it ships no pre-generated bindings: libclang again.
//! * `linuxvideo` 0.3.5 is pure Rust and builds anywhere, but its streaming API hides what this
//!   process must see: a dequeued buffer exposes only its bytes and an error bit, not the
//!   timestamp, the timestamp clock flags or the sequence number, and its raw bindings are
//!   private. Its output stream also queues output buffers with the capture buffer type.
//!
//! The part of the ABI needed is ten ioctls and seven structs; their sizes and numbers are pinned
//! by tests against the kernel's values, so building by hand costs less than any of the three.

use std::ffi::CString;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::os::unix::ffi::OsStrExt;
use std::path::Path;
use std::time::Duration;

use stair_runtime::clock;

use super::format::{self, FormatRejection, Layout, PixFormat};
use super::sys::{self, v4l2_buffer, v4l2_format, v4l2_requestbuffers};
use shm_types::{FRAME_HEIGHT, FRAME_WIDTH};

/// Why the capture could not start or stopped; each names the counter the heartbeat carries.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// The node is missing or cannot be opened (not there yet, vanished, no permission).
    #[error("opening {0}")]
    Open(#[source] io::Error),
    /// The node is not a streaming video capture device.
    #[error("not a streaming video capture device (driver {driver}, capabilities {caps:#x})")]
    NotCapture { driver: String, caps: u32 },
    /// The driver insists on a format that cannot become a `CameraFrame`.
    #[error("format refused: {0}")]
    Format(FormatRejection),
    /// An ioctl, `mmap` or `poll` failed (ENODEV and EIO when the device vanishes or breaks).
    #[error("{op}")]
    Io {
        op: &'static str,
        #[source]
        err: io::Error,
    },
    /// The driver signalled an error condition on the stream (`POLLERR`).
    #[error("the driver reported an error on the stream")]
    Stream,
}

impl CaptureError {
    /// The heartbeat counter this failure adds to.
    pub fn reason(&self) -> &'static str {
        match self {
            Self::Open(_) => "open_failed",
            Self::NotCapture { .. } => "not_capture",
            Self::Format(r) => r.reason(),
            Self::Io { err, .. } if err.raw_os_error() == Some(libc::ENODEV) => "device_gone",
            Self::Io { .. } => "device_io",
            Self::Stream => "stream_error",
        }
    }
}

fn io_err(op: &'static str) -> CaptureError {
    CaptureError::Io {
        op,
        err: io::Error::last_os_error(),
    }
}

/// `ioctl` retried on EINTR.
///
/// # Safety
/// `arg` must be the struct the request's number encodes.
unsafe fn ioctl<T>(fd: RawFd, request: u64, arg: *mut T) -> io::Result<()> {
    loop {
        // SAFETY: the caller passes the struct the request expects.
        let r = unsafe { libc::ioctl(fd, request as _, arg) };
        if r != -1 {
            return Ok(());
        }
        let e = io::Error::last_os_error();
        if e.raw_os_error() != Some(libc::EINTR) {
            return Err(e);
        }
    }
}

/// What the driver says about itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceInfo {
    pub driver: String,
    pub card: String,
    pub bus_info: String,
    /// The node's own capabilities (`device_caps` where the driver provides them).
    pub caps: u32,
}

/// Open a node and ask it what it is (`VIDIOC_QUERYCAP`): the capture and the simulator's sink
/// share this.
pub fn open_node(path: &Path, flags: i32) -> Result<(OwnedFd, DeviceInfo), CaptureError> {
    let c = CString::new(path.as_os_str().as_bytes())
        .map_err(|_| CaptureError::Open(io::Error::from(io::ErrorKind::InvalidInput)))?;
    // SAFETY: a valid C string; the returned fd is owned below.
    let raw = unsafe { libc::open(c.as_ptr(), flags | libc::O_CLOEXEC) };
    if raw < 0 {
        return Err(CaptureError::Open(io::Error::last_os_error()));
    }
    // SAFETY: `raw` is a fresh fd nobody else owns.
    let fd = unsafe { OwnedFd::from_raw_fd(raw) };
    let mut cap: sys::v4l2_capability = sys::zeroed();
    // SAFETY: QUERYCAP takes a v4l2_capability.
    unsafe { ioctl(fd.as_raw_fd(), sys::VIDIOC_QUERYCAP, &mut cap) }.map_err(|err| CaptureError::Io {
        op: "VIDIOC_QUERYCAP",
        err,
    })?;
    let caps = if cap.capabilities & sys::V4L2_CAP_DEVICE_CAPS != 0 {
        cap.device_caps
    } else {
        cap.capabilities
    };
    let info = DeviceInfo {
        driver: sys::c_str(&cap.driver),
        card: sys::c_str(&cap.card),
        bus_info: sys::c_str(&cap.bus_info),
        caps,
    };
    Ok((fd, info))
}

/// Set (`S_FMT`) a 640x480 format of `pixelformat` on a buffer type; the driver's answer, which
/// may differ. A driver that refuses `S_FMT` outright (v4l2loopback while its writer holds another
/// format) is asked for its current format instead, so the refusal is counted by what it is.
pub fn set_format(fd: RawFd, buf_type: u32, pixelformat: u32) -> Result<PixFormat, CaptureError> {
    let mut f: v4l2_format = sys::zeroed();
    f.type_ = buf_type;
    f.fmt.pix = sys::v4l2_pix_format {
        width: FRAME_WIDTH as u32,
        height: FRAME_HEIGHT as u32,
        pixelformat,
        field: sys::V4L2_FIELD_NONE,
        ..Default::default()
    };
    // SAFETY: S_FMT and G_FMT take a v4l2_format.
    if unsafe { ioctl(fd, sys::VIDIOC_S_FMT, &mut f) }.is_err() {
        f = sys::zeroed();
        f.type_ = buf_type;
        unsafe { ioctl(fd, sys::VIDIOC_G_FMT, &mut f) }.map_err(|err| CaptureError::Io {
            op: "VIDIOC_G_FMT",
            err,
        })?;
    }
    // SAFETY: the pix member is the one the video buffer types use.
    let p = unsafe { f.fmt.pix };
    Ok(PixFormat {
        width: p.width,
        height: p.height,
        pixelformat: p.pixelformat,
        bytesperline: p.bytesperline,
        sizeimage: p.sizeimage,
    })
}

/// Ask the driver for `hz` frames a second (`VIDIOC_S_PARM`); the driver picks the nearest rate
/// it has, and one without the ioctl keeps its own.
fn set_frame_rate(fd: RawFd, hz: f64) {
    let mut p: sys::v4l2_streamparm = sys::zeroed();
    p.type_ = sys::V4L2_BUF_TYPE_VIDEO_CAPTURE;
    p.parm.capture = sys::v4l2_captureparm {
        timeperframe: sys::v4l2_fract {
            numerator: 1000,
            denominator: (hz * 1000.0).round() as u32,
        },
        ..Default::default()
    };
    // SAFETY: S_PARM takes a v4l2_streamparm. Best effort: the result is read back by G_PARM.
    let _ = unsafe { ioctl(fd, sys::VIDIOC_S_PARM, &mut p) };
}

/// One mmap'd driver buffer.
#[derive(Debug)]
struct Mapping {
    ptr: *mut libc::c_void,
    len: usize,
}

/// One dequeued buffer, borrowed in place from the driver's mapping until the closure returns.
#[derive(Debug)]
pub struct Frame<'a> {
    /// The used bytes of the buffer.
    pub data: &'a [u8],
    pub sequence: u32,
    pub flags: u32,
    pub tv_sec: i64,
    pub tv_usec: i64,
    /// CLOCK_MONOTONIC when `VIDIOC_DQBUF` returned: machine time, the driver's clock (not the
    /// runtime's world time, which a real-time factor slows).
    pub dequeued_ns: u64,
}

/// A streaming capture node (mmap buffers, `STREAMON`ed); streaming stops and the buffers are
/// unmapped on drop.
#[derive(Debug)]
pub struct Capture {
    fd: OwnedFd,
    info: DeviceInfo,
    format: PixFormat,
    layout: Layout,
    buffers: Vec<Mapping>,
}

impl Capture {
    /// Open `path`, negotiate 640x480 GREY (else YUYV), ask for `rate_hz` frames a second (best
    /// effort: drivers that cannot keep their own rate; the probe shows the result), map
    /// `buffer_count` buffers, queue them and start streaming.
    pub fn open(path: &Path, buffer_count: u32, rate_hz: Option<f64>) -> Result<Self, CaptureError> {
        let (fd, info) = open_node(path, libc::O_RDWR | libc::O_NONBLOCK)?;
        if info.caps & sys::V4L2_CAP_VIDEO_CAPTURE == 0 || info.caps & sys::V4L2_CAP_STREAMING == 0 {
            return Err(CaptureError::NotCapture {
                driver: info.driver,
                caps: info.caps,
            });
        }
        let raw = fd.as_raw_fd();
        let capture = sys::V4L2_BUF_TYPE_VIDEO_CAPTURE;
        let mut format = set_format(raw, capture, format::GREY)?;
        if format.pixelformat != format::GREY {
            format = set_format(raw, capture, format::YUYV)?;
        }
        let layout = format::accept(&format).map_err(CaptureError::Format)?;
        if let Some(hz) = rate_hz.filter(|hz| hz.is_finite() && *hz > 0.0) {
            set_frame_rate(raw, hz);
        }
        let mut this = Self {
            fd,
            info,
            format,
            layout,
            buffers: Vec::new(),
        };
        this.map_buffers(buffer_count)?;
        for index in 0..this.buffers.len() as u32 {
            this.queue(index)?;
        }
        let mut t = capture as i32;
        // SAFETY: STREAMON takes the buffer type as an int.
        unsafe { ioctl(raw, sys::VIDIOC_STREAMON, &mut t) }.map_err(|err| CaptureError::Io {
            op: "VIDIOC_STREAMON",
            err,
        })?;
        Ok(this)
    }

    fn map_buffers(&mut self, count: u32) -> Result<(), CaptureError> {
        let raw = self.fd.as_raw_fd();
        let mut req = v4l2_requestbuffers {
            count,
            type_: sys::V4L2_BUF_TYPE_VIDEO_CAPTURE,
            memory: sys::V4L2_MEMORY_MMAP,
            ..Default::default()
        };
        // SAFETY: REQBUFS takes a v4l2_requestbuffers.
        unsafe { ioctl(raw, sys::VIDIOC_REQBUFS, &mut req) }.map_err(|err| CaptureError::Io {
            op: "VIDIOC_REQBUFS",
            err,
        })?;
        if req.count == 0 {
            return Err(CaptureError::Io {
                op: "VIDIOC_REQBUFS",
                err: io::Error::from_raw_os_error(libc::ENOMEM),
            });
        }
        for index in 0..req.count {
            let mut b = self.buffer(index);
            // SAFETY: QUERYBUF takes a v4l2_buffer.
            unsafe { ioctl(raw, sys::VIDIOC_QUERYBUF, &mut b) }.map_err(|err| CaptureError::Io {
                op: "VIDIOC_QUERYBUF",
                err,
            })?;
            // SAFETY: maps the driver's buffer at the offset it gave; unmapped in Drop.
            let ptr = unsafe {
                libc::mmap(
                    std::ptr::null_mut(),
                    b.length as usize,
                    libc::PROT_READ,
                    libc::MAP_SHARED,
                    raw,
                    b.m.offset as libc::off_t,
                )
            };
            if ptr == libc::MAP_FAILED {
                return Err(io_err("mmap"));
            }
            self.buffers.push(Mapping {
                ptr,
                len: b.length as usize,
            });
        }
        Ok(())
    }

    fn buffer(&self, index: u32) -> v4l2_buffer {
        let mut b: v4l2_buffer = sys::zeroed();
        b.index = index;
        b.type_ = sys::V4L2_BUF_TYPE_VIDEO_CAPTURE;
        b.memory = sys::V4L2_MEMORY_MMAP;
        b
    }

    fn queue(&self, index: u32) -> Result<(), CaptureError> {
        let mut b = self.buffer(index);
        // SAFETY: QBUF takes a v4l2_buffer.
        unsafe { ioctl(self.fd.as_raw_fd(), sys::VIDIOC_QBUF, &mut b) }.map_err(|err| CaptureError::Io {
            op: "VIDIOC_QBUF",
            err,
        })
    }

    pub fn info(&self) -> &DeviceInfo {
        &self.info
    }

    /// The format the driver streams (accepted by [`format::accept`]).
    pub fn format(&self) -> PixFormat {
        self.format
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    pub fn buffer_count(&self) -> usize {
        self.buffers.len()
    }

    /// The driver's nominal frame interval (`VIDIOC_G_PARM`) as (numerator, denominator) seconds,
    /// if it tells.
    pub fn frame_interval(&self) -> Option<(u32, u32)> {
        let mut p: sys::v4l2_streamparm = sys::zeroed();
        p.type_ = sys::V4L2_BUF_TYPE_VIDEO_CAPTURE;
        // SAFETY: G_PARM takes a v4l2_streamparm; capture is the member for a capture type.
        unsafe { ioctl(self.fd.as_raw_fd(), sys::VIDIOC_G_PARM, &mut p) }.ok()?;
        let t = unsafe { p.parm.capture.timeperframe };
        (t.numerator > 0 && t.denominator > 0).then_some((t.numerator, t.denominator))
    }

    /// Wait up to `timeout` for a filled buffer: `true` if one is ready. The fd is pollable, so
    /// the process sleeps in the kernel until the frame, not on a timer.
    pub fn wait(&self, timeout: Duration) -> Result<bool, CaptureError> {
        let mut p = libc::pollfd {
            fd: self.fd.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: one valid pollfd.
        let r = unsafe { libc::poll(&mut p, 1, ms) };
        if r < 0 {
            let err = io::Error::last_os_error();
            return if err.raw_os_error() == Some(libc::EINTR) {
                Ok(false)
            } else {
                Err(CaptureError::Io { op: "poll", err })
            };
        }
        if p.revents & libc::POLLIN != 0 {
            return Ok(true);
        }
        if p.revents & (libc::POLLERR | libc::POLLHUP | libc::POLLNVAL) != 0 {
            return Err(CaptureError::Stream);
        }
        Ok(false)
    }

    /// Dequeue one filled buffer, if any, hand it to `f` in place, and queue it again. `None` when
    /// no buffer is ready.
    pub fn dequeue<T>(&mut self, f: impl FnOnce(&Frame<'_>) -> T) -> Result<Option<T>, CaptureError> {
        let mut b = self.buffer(0);
        // SAFETY: DQBUF takes a v4l2_buffer.
        if let Err(err) = unsafe { ioctl(self.fd.as_raw_fd(), sys::VIDIOC_DQBUF, &mut b) } {
            return if err.raw_os_error() == Some(libc::EAGAIN) {
                Ok(None)
            } else {
                Err(CaptureError::Io {
                    op: "VIDIOC_DQBUF",
                    err,
                })
            };
        }
        let dequeued_ns = clock::machine_monotonic_ns();
        let Some(m) = self.buffers.get(b.index as usize) else {
            return Err(CaptureError::Io {
                op: "VIDIOC_DQBUF",
                err: io::Error::from_raw_os_error(libc::EINVAL),
            });
        };
        let used = (b.bytesused as usize).min(m.len);
        // SAFETY: the driver filled the buffer and does not touch it until it is queued again,
        // which happens only after `f` returned and the slice is gone.
        let data = unsafe { std::slice::from_raw_parts(m.ptr as *const u8, used) };
        let frame = Frame {
            data,
            sequence: b.sequence,
            flags: b.flags,
            tv_sec: b.timestamp.tv_sec,
            tv_usec: b.timestamp.tv_usec,
            dequeued_ns,
        };
        let out = f(&frame);
        self.queue(b.index)?;
        Ok(Some(out))
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        let mut t = sys::V4L2_BUF_TYPE_VIDEO_CAPTURE as i32;
        // SAFETY: STREAMOFF takes the buffer type; best effort (the device may be gone).
        let _ = unsafe { ioctl(self.fd.as_raw_fd(), sys::VIDIOC_STREAMOFF, &mut t) };
        for m in &self.buffers {
            // SAFETY: each mapping was made by `map_buffers` with this length.
            unsafe { libc::munmap(m.ptr, m.len) };
        }
    }
}
