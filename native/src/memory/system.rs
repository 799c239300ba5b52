//! What the operating system says about memory: the machine's physical and available bytes, and this
//! process's peak resident set, each read the way its OS reports it.
//!
//! | OS | physical | available | peak resident |
//! |---|---|---|---|
//! | Linux | `/proc/meminfo` MemTotal | MemAvailable | `/proc/self/status` VmHWM (KiB) |
//! | macOS | `sysctl hw.memsize` | free + inactive + speculative pages (`host_statistics64`) | `getrusage` ru_maxrss (bytes) |
//! | Windows | `GlobalMemoryStatusEx` ullTotalPhys | ullAvailPhys | `K32GetProcessMemoryInfo` PeakWorkingSetSize |
//!
//! Any other OS reads nothing ([`SOURCE`] is `"none"`): the budget then falls back to a fixed size, said
//! where it is used, rather than a guess dressed as a reading.

/// The machine's memory, bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct SystemMemory {
    /// Installed physical memory.
    pub physical: usize,
    /// What the OS could hand out now without swapping (its own estimate: page cache it would drop counts);
    /// `None` where the OS gave its size but not this.
    pub available: Option<usize>,
}

/// Where [`memory`] and [`peak_resident`] read from on this build's OS.
#[cfg(target_os = "linux")]
pub const SOURCE: &str = "linux: /proc/meminfo, /proc/self/status";
#[cfg(target_os = "macos")]
pub const SOURCE: &str = "macos: sysctl hw.memsize, host_statistics64, getrusage";
#[cfg(windows)]
pub const SOURCE: &str = "windows: GlobalMemoryStatusEx, K32GetProcessMemoryInfo";
#[cfg(not(any(target_os = "linux", target_os = "macos", windows)))]
pub const SOURCE: &str = "none";

/// Physical and available memory, or `None` where the OS would not say.
pub fn memory() -> Option<SystemMemory> {
    os::memory()
}

/// This process's peak resident set (its high-water mark of physical memory in use), bytes.
pub fn peak_resident() -> Option<usize> {
    os::peak_resident()
}

#[cfg(target_os = "macos")]
fn rusage_maxrss() -> Option<i64> {
    let mut u = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage writes the struct it is given; RUSAGE_SELF cannot fail on a valid pointer.
    let ok = unsafe { libc::getrusage(libc::RUSAGE_SELF, u.as_mut_ptr()) } == 0;
    ok.then(|| unsafe { u.assume_init() }.ru_maxrss as i64)
}

#[cfg(target_os = "linux")]
mod os {
    use super::SystemMemory;

    pub fn memory() -> Option<SystemMemory> {
        let text = std::fs::read_to_string("/proc/meminfo").ok()?;
        let field = |name: &str| {
            text.lines()
                .find(|l| l.starts_with(name))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<usize>().ok())
                .map(|kb| kb * 1024)
        };
        let physical = field("MemTotal:")?;
        // MemAvailable exists since Linux 3.14; before it, free memory is the closest the kernel says.
        let available = field("MemAvailable:").or_else(|| field("MemFree:"));
        Some(SystemMemory { physical, available })
    }

    /// VmHWM, the high-water mark of this image's resident set. Not getrusage's ru_maxrss, which Linux
    /// carries over exec from the image before (a test binary started by cargo read cargo's 47 MB).
    pub fn peak_resident() -> Option<usize> {
        let text = std::fs::read_to_string("/proc/self/status").ok()?;
        let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
        line.split_whitespace().nth(1)?.parse::<usize>().ok().map(|kb| kb * 1024)
    }
}

#[cfg(target_os = "macos")]
mod os {
    use super::SystemMemory;

    pub fn memory() -> Option<SystemMemory> {
        let mut physical: u64 = 0;
        let mut len = std::mem::size_of::<u64>();
        // SAFETY: hw.memsize is a u64; sysctlbyname writes at most `len` bytes.
        let ok = unsafe {
            libc::sysctlbyname(c"hw.memsize".as_ptr(), (&mut physical as *mut u64).cast(), &mut len, std::ptr::null_mut(), 0)
        } == 0;
        if !ok || physical == 0 {
            return None;
        }
        Some(SystemMemory { physical: physical as usize, available: available() })
    }

    /// Pages macOS would hand out without swapping: free, inactive and speculative (purgeable pages are
    /// counted among the active and inactive ones already).
    #[allow(deprecated)] // libc points mach calls at the mach2 crate; these two are stable system ABI.
    fn available() -> Option<usize> {
        let mut stats = std::mem::MaybeUninit::<libc::vm_statistics64>::zeroed();
        let mut count = libc::HOST_VM_INFO64_COUNT;
        // SAFETY: host_statistics64 fills at most `count` integers of the struct it is given.
        let kr = unsafe {
            libc::host_statistics64(libc::mach_host_self(), libc::HOST_VM_INFO64, stats.as_mut_ptr().cast(), &mut count)
        };
        if kr != libc::KERN_SUCCESS {
            return None;
        }
        let s = unsafe { stats.assume_init() };
        let pages = s.free_count as usize + s.inactive_count as usize + s.speculative_count as usize;
        // SAFETY: vm_page_size is set by the system before main.
        Some(pages * unsafe { libc::vm_page_size } as usize)
    }

    pub fn peak_resident() -> Option<usize> {
        // macOS reports ru_maxrss in bytes.
        super::rusage_maxrss().map(|b| b as usize)
    }
}

#[cfg(windows)]
mod os {
    use super::SystemMemory;
    use windows_sys::Win32::System::ProcessStatus::{K32GetProcessMemoryInfo, PROCESS_MEMORY_COUNTERS};
    use windows_sys::Win32::System::SystemInformation::{GlobalMemoryStatusEx, MEMORYSTATUSEX};
    use windows_sys::Win32::System::Threading::GetCurrentProcess;

    pub fn memory() -> Option<SystemMemory> {
        // SAFETY: a zeroed MEMORYSTATUSEX with its dwLength set is what GlobalMemoryStatusEx expects.
        let mut m: MEMORYSTATUSEX = unsafe { std::mem::zeroed() };
        m.dwLength = std::mem::size_of::<MEMORYSTATUSEX>() as u32;
        let ok = unsafe { GlobalMemoryStatusEx(&mut m) } != 0;
        (ok && m.ullTotalPhys > 0)
            .then(|| SystemMemory { physical: m.ullTotalPhys as usize, available: Some(m.ullAvailPhys as usize) })
    }

    pub fn peak_resident() -> Option<usize> {
        // SAFETY: the counters struct is plain data; `cb` tells the call its size.
        let mut c: PROCESS_MEMORY_COUNTERS = unsafe { std::mem::zeroed() };
        let cb = std::mem::size_of::<PROCESS_MEMORY_COUNTERS>() as u32;
        c.cb = cb;
        let ok = unsafe { K32GetProcessMemoryInfo(GetCurrentProcess(), &mut c, cb) } != 0;
        ok.then_some(c.PeakWorkingSetSize)
    }
}

#[cfg(not(any(target_os = "linux", target_os = "macos", windows)))]
mod os {
    pub fn memory() -> Option<super::SystemMemory> {
        None
    }
    pub fn peak_resident() -> Option<usize> {
        None
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    fn status_kib(field: &str) -> usize {
        let s = std::fs::read_to_string("/proc/self/status").unwrap();
        let line = s.lines().find(|l| l.starts_with(field)).unwrap();
        line.split_whitespace().nth(1).unwrap().parse::<usize>().unwrap() * 1024
    }

    #[test]
    fn physical_memory_agrees_with_sysconf() {
        let m = memory().expect("Linux reports its memory");
        // SAFETY: sysconf only reads.
        let pages = unsafe { libc::sysconf(libc::_SC_PHYS_PAGES) } as usize;
        let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) } as usize;
        assert_eq!(m.physical, pages * page);
        let available = m.available.expect("Linux reports MemAvailable");
        assert!(available > 0 && available <= m.physical, "{m:?}");
        assert_eq!(crate::memory::default_budget(), m.physical / 2);
    }

    #[test]
    fn the_peak_is_the_kernels_high_water_mark() {
        // Read here by hand and by the module in between; other tests' threads may raise it between the
        // reads, never lower it. Then 64 MiB more touched must show.
        let before = status_kib("VmHWM:");
        let peak = peak_resident().expect("Linux reports the peak");
        let after = status_kib("VmHWM:");
        assert!(before <= peak && peak <= after, "VmHWM {before} <= peak {peak} <= VmHWM {after}");
        let block = vec![1u8; 64 << 20];
        let (rss, peak) = (status_kib("VmRSS:"), peak_resident().unwrap());
        assert!(peak >= rss && peak >= 64 << 20, "peak {peak} below the resident {rss} with 64 MiB touched");
        assert_eq!(block.iter().map(|&b| b as usize).sum::<usize>(), 64 << 20);
    }
}
