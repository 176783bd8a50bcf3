//! The V4L2 camera sink (`stairsim --camera-output DEV`): the rendered frames written to a V4L2
//! output node as 640x480 GREY with `write(2)`, so `acq-camera` captures them from the node that
//! loops the output back (v4l2loopback: the same node; vivid: its capture node on the same
//! instance), exactly as it would the robot's frame grabber. The I/O only; the world that renders
//! the frames stays I/O-free.
//!
//! The node is opened non-blocking: a reader that is not keeping up must never hold the physics
//! loop, so a frame the driver cannot take at once is dropped and counted. The few structs of the
//! kernel's V4L2 ABI needed are written out here over `libc` (no bindgen; the capture side in
//! `acquisition::camera::sys` has the rest, with the sizes pinned by tests).

use std::ffi::CString;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};

use shm_types::{FRAME_HEIGHT, FRAME_WIDTH};

const BUF_TYPE_VIDEO_OUTPUT: u32 = 2;
const FIELD_NONE: u32 = 1;
const CAP_VIDEO_CAPTURE: u32 = 0x1;
const CAP_VIDEO_OUTPUT: u32 = 0x2;
const CAP_DEVICE_CAPS: u32 = 0x8000_0000;
/// 8-bit greyscale (`V4L2_PIX_FMT_GREY`).
pub const GREY: u32 = u32::from_le_bytes(*b"GREY");
/// Packed 4:2:2 `Y0 U Y1 V` (`V4L2_PIX_FMT_YUYV`).
pub const YUYV: u32 = u32::from_le_bytes(*b"YUYV");

/// `struct v4l2_capability`.
#[repr(C)]
#[derive(Clone, Copy)]
struct Capability {
    driver: [u8; 16],
    card: [u8; 32],
    bus_info: [u8; 32],
    version: u32,
    capabilities: u32,
    device_caps: u32,
    reserved: [u32; 3],
}

/// `struct v4l2_pix_format`.
#[repr(C)]
#[derive(Clone, Copy, Default)]
struct PixFormat {
    width: u32,
    height: u32,
    pixelformat: u32,
    field: u32,
    bytesperline: u32,
    sizeimage: u32,
    colorspace: u32,
    priv_: u32,
    flags: u32,
    ycbcr_enc: u32,
    quantization: u32,
    xfer_func: u32,
}

/// `struct v4l2_format` (its 200-byte union is 8-aligned: 208 bytes).
#[repr(C)]
#[derive(Clone, Copy)]
struct Format {
    type_: u32,
    /// The union is 8-aligned (its `v4l2_window` member holds pointers), so it starts at 8.
    _pad: u32,
    pix: PixFormat,
    _rest: [u8; 200 - 48],
    _align: [u64; 0],
}

const VIDIOC_QUERYCAP: u64 = (2 << 30) | ((size_of::<Capability>() as u64) << 16) | (0x56 << 8);
const VIDIOC_S_FMT: u64 = (3 << 30) | (208 << 16) | (0x56 << 8) | 5;

/// What a node says about itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    pub driver: String,
    pub bus_info: String,
    pub caps: u32,
}

fn c_str(raw: &[u8]) -> String {
    let len = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
    String::from_utf8_lossy(&raw[..len]).into_owned()
}

fn open(path: &Path, flags: i32) -> io::Result<OwnedFd> {
    let c = CString::new(path.as_os_str().as_bytes())
        .map_err(|_| io::Error::from(io::ErrorKind::InvalidInput))?;
    // SAFETY: a valid C string; the fd is owned at once.
    let raw = unsafe { libc::open(c.as_ptr(), flags | libc::O_CLOEXEC) };
    if raw < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: a fresh fd nobody else owns.
    Ok(unsafe { OwnedFd::from_raw_fd(raw) })
}

fn query(fd: &OwnedFd) -> io::Result<NodeInfo> {
    // SAFETY: all-integer struct; QUERYCAP fills it.
    let mut cap: Capability = unsafe { std::mem::zeroed() };
    if unsafe { libc::ioctl(fd.as_raw_fd(), VIDIOC_QUERYCAP as _, &mut cap) } < 0 {
        return Err(io::Error::last_os_error());
    }
    let caps = if cap.capabilities & CAP_DEVICE_CAPS != 0 {
        cap.device_caps
    } else {
        cap.capabilities
    };
    Ok(NodeInfo {
        driver: c_str(&cap.driver),
        bus_info: c_str(&cap.bus_info),
        caps,
    })
}

/// The node's driver, bus and capabilities.
pub fn node_info(path: &Path) -> io::Result<NodeInfo> {
    query(&open(path, libc::O_RDWR | libc::O_NONBLOCK)?)
}

/// The output node whose frames `capture` delivers: the capture node itself if it also takes
/// output (v4l2loopback with `exclusive_caps=0`, whose writer and reader share one node), else the
/// output node of the same driver instance (same bus, as vivid's pair of nodes is).
pub fn loop_output_for(capture: &Path) -> io::Result<PathBuf> {
    let info = node_info(capture)?;
    if info.caps & CAP_VIDEO_OUTPUT != 0 {
        return Ok(capture.to_path_buf());
    }
    let mut nodes: Vec<PathBuf> = std::fs::read_dir("/dev")?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("video"))
        })
        .collect();
    nodes.sort();
    for node in nodes {
        if let Ok(other) = node_info(&node)
            && other.bus_info == info.bus_info
            && other.driver == info.driver
            && other.caps & CAP_VIDEO_OUTPUT != 0
        {
            return Ok(node);
        }
    }
    Err(io::Error::new(
        io::ErrorKind::NotFound,
        format!(
            "no V4L2 output node loops into {} (driver {}, bus {}; capture-only: {})",
            capture.display(),
            info.driver,
            info.bus_info,
            info.caps & CAP_VIDEO_CAPTURE != 0
        ),
    ))
}

/// Counts of a sink's writes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SinkStats {
    pub written: u64,
    /// The driver could not take the frame at once (no free buffer): dropped.
    pub busy: u64,
    /// The driver took fewer bytes than a frame, or the write failed.
    pub failed: u64,
}

/// A V4L2 output node set to 640x480 GREY.
#[derive(Debug)]
pub struct V4l2Sink {
    fd: OwnedFd,
    path: PathBuf,
    pub stats: SinkStats,
}

impl V4l2Sink {
    /// Open `path` and set 640x480 GREY on its output; any other format the driver answers with is
    /// an error (the capture side would refuse it anyway).
    pub fn open(path: &Path) -> io::Result<Self> {
        Self::open_format(path, FRAME_WIDTH as u32, FRAME_HEIGHT as u32, GREY)
    }

    /// Open `path` with another output format (`pixelformat` a V4L2 fourcc; GREY and YUYV are
    /// packed at 1 and 2 bytes a pixel): the tests' writer of formats the capture must reduce or
    /// refuse. The driver must take exactly this format.
    pub fn open_format(path: &Path, width: u32, height: u32, pixelformat: u32) -> io::Result<Self> {
        let fd = open(path, libc::O_RDWR | libc::O_NONBLOCK)?;
        let info = query(&fd)?;
        if info.caps & CAP_VIDEO_OUTPUT == 0 {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("{} ({}) is not a video output node", path.display(), info.driver),
            ));
        }
        // SAFETY: all-integer struct; S_FMT reads and fills it.
        let mut f: Format = unsafe { std::mem::zeroed() };
        f.type_ = BUF_TYPE_VIDEO_OUTPUT;
        let bytes_per_pixel = if pixelformat == GREY { 1 } else { 2 };
        f.pix = PixFormat {
            width,
            height,
            pixelformat,
            field: FIELD_NONE,
            bytesperline: width * bytes_per_pixel,
            sizeimage: width * height * bytes_per_pixel,
            ..Default::default()
        };
        if unsafe { libc::ioctl(fd.as_raw_fd(), VIDIOC_S_FMT as _, &mut f) } < 0 {
            return Err(io::Error::last_os_error());
        }
        let p = f.pix;
        if p.width != width || p.height != height || p.pixelformat != pixelformat {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "{} took {}x{} {:#x} instead of {width}x{height} {pixelformat:#x}",
                    path.display(),
                    p.width,
                    p.height,
                    p.pixelformat
                ),
            ));
        }
        Ok(Self {
            fd,
            path: path.to_path_buf(),
            stats: SinkStats::default(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Write one frame (640x480 bytes); never blocks. `Err` only for a node that failed for good
    /// (ENODEV, EIO): the caller reopens or gives up.
    pub fn write(&mut self, pixels: &[u8]) -> io::Result<()> {
        // SAFETY: writes from a valid slice.
        let n = unsafe { libc::write(self.fd.as_raw_fd(), pixels.as_ptr().cast(), pixels.len()) };
        if n < 0 {
            let e = io::Error::last_os_error();
            return match e.raw_os_error() {
                Some(libc::EAGAIN) | Some(libc::EBUSY) | Some(libc::EINTR) => {
                    self.stats.busy += 1;
                    Ok(())
                }
                Some(libc::ENODEV) | Some(libc::EIO) => Err(e),
                _ => {
                    self.stats.failed += 1;
                    Ok(())
                }
            };
        }
        if n as usize == pixels.len() {
            self.stats.written += 1;
        } else {
            self.stats.failed += 1;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn abi_sizes_and_numbers_match_the_kernel() {
        assert_eq!(size_of::<Capability>(), 104);
        assert_eq!(size_of::<Format>(), 208);
        assert_eq!(std::mem::offset_of!(Format, pix), 8);
        assert_eq!(VIDIOC_QUERYCAP, 0x8068_5600);
        assert_eq!(VIDIOC_S_FMT, 0xc0d0_5605);
        assert_eq!(GREY, 0x5945_5247);
    }

    #[test]
    fn a_missing_node_is_an_error_not_a_panic() {
        assert!(V4l2Sink::open(Path::new("/nonexistent/video99")).is_err());
        assert!(loop_output_for(Path::new("/nonexistent/video99")).is_err());
    }
}
