//! Real-time scheduling for the threads that keep a rig's deadline: the host's loop thread (its
//! answer must reach the rig within a tick, 2.5 ms, and four late ticks trip the watchdog) and
//! the emulator's rig thread (it stands in for a microcontroller's own clock).
//!
//! [`request`] asks the OS for `SCHED_FIFO` at a moderate priority for the calling thread (and,
//! optionally, locks the process's memory so that a page fault never stalls a tick). Where that
//! is not allowed (no privilege, no rtkit), it says so once per process, with the one command
//! that grants it, and the thread goes on at normal priority: a busy machine can then delay it.
//!
//! **Core pinning.** Priority alone is not enough on a kernel built with `PREEMPT_NONE` (common on
//! servers and VMs): a real-time thread that wakes while another thread of any priority is inside
//! the kernel (a page fault, a big `munmap`, a software rasteriser's buffer traffic) waits until
//! that thread leaves the kernel, measured here at up to 10 ms with the viewer drawing on
//! lavapipe, as long as four missed ticks. So where the machine has at least two cores, a
//! real-time thread is also pinned to the last core ([`rt_core`]), and the viewer keeps its UI
//! thread, and the rasteriser threads it starts, off that core ([`avoid_rt_core`]).
//! `RIG_NO_PIN=1` turns pinning off.

use std::sync::Mutex;

/// The default `SCHED_FIFO` priority: above ordinary threads and below the kernel's own
/// interrupt threads (50), like audio servers use.
pub const DEFAULT_PRIORITY: u8 = 20;

/// The emulator's rig thread (`rig emulate`): above the host loops ([`DEFAULT_PRIORITY`]), as a
/// microcontroller's timer interrupt is above anything the host does.
pub const EMULATOR_PRIORITY: u8 = 30;

/// What [`request`] got.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RealtimeStatus {
    /// The thread runs with `SCHED_FIFO` at this priority.
    Granted {
        /// The priority (1–99).
        priority: u8,
        /// Whether the memory is locked (`mlockall`).
        memory_locked: bool,
    },
    /// The OS refused; the thread runs at normal priority.
    Refused {
        /// The OS's reason.
        reason: String,
    },
    /// Not asked for (`RIG_NO_RT=1`, or a platform without it).
    Off,
}

impl RealtimeStatus {
    /// A short text for a status line: "real-time: SCHED_FIFO 20" or why not.
    pub fn short(&self) -> String {
        match self {
            RealtimeStatus::Granted { priority, .. } => format!("real-time: SCHED_FIFO {priority}"),
            RealtimeStatus::Refused { .. } => "real-time: refused (normal priority)".into(),
            RealtimeStatus::Off => "real-time: off".into(),
        }
    }

    /// Whether real-time scheduling is on.
    pub fn granted(&self) -> bool {
        matches!(self, RealtimeStatus::Granted { .. })
    }
}

/// How to grant real-time scheduling to an unprivileged user: the one line to run.
pub const HOW_TO_GRANT: &str = "to grant it, run once `sudo setcap cap_sys_nice,cap_ipc_lock+ep \
     \"$(command -v rig)\"` (or add `@realtime - rtprio 50` and `@realtime - memlock unlimited` \
     to /etc/security/limits.conf and join the realtime group); RIG_NO_RT=1 turns it off";

static WARNED: Mutex<bool> = Mutex::new(false);

/// Asks for `SCHED_FIFO` at `priority` for the calling thread, and `mlockall` when
/// `lock_memory`. On refusal, prints one line to stderr (once per process) naming `who` (for
/// example "the loop thread") and [`HOW_TO_GRANT`]. `RIG_NO_RT=1` skips it ([`RealtimeStatus::Off`]).
pub fn request(who: &str, priority: u8, lock_memory: bool) -> RealtimeStatus {
    if std::env::var("RIG_NO_RT").is_ok_and(|v| v == "1") {
        return RealtimeStatus::Off;
    }
    let status = os::set_fifo(priority, lock_memory);
    if status.granted() {
        pin_to_rt_core();
    }
    if let RealtimeStatus::Refused { reason } = &status
        && let Ok(mut warned) = WARNED.lock()
        && !*warned
    {
        *warned = true;
        eprintln!(
            "note: {who} runs at normal priority: real-time scheduling was refused ({reason}); \
             a busy machine can delay it past the rig's deadline; {HOW_TO_GRANT}"
        );
    }
    status
}

/// Real-time scheduling for the calling thread until dropped: [`request`], then back to normal
/// scheduling (for a thread that runs a loop and then goes on with other work, like `rig run`'s
/// main thread between scenarios).
#[derive(Debug)]
pub struct RealtimeScope {
    status: RealtimeStatus,
}

impl RealtimeScope {
    /// [`request`]s real-time scheduling for the calling thread.
    pub fn enter(who: &str, priority: u8) -> Self {
        RealtimeScope {
            status: request(who, priority, false),
        }
    }

    /// What [`request`] got.
    pub fn status(&self) -> &RealtimeStatus {
        &self.status
    }
}

impl Drop for RealtimeScope {
    fn drop(&mut self) {
        if self.status.granted() {
            os::set_normal();
            os::set_affinity(None);
        }
    }
}

/// Pinning is on unless `RIG_NO_PIN=1`.
fn pinning_on() -> bool {
    !std::env::var("RIG_NO_PIN").is_ok_and(|v| v == "1")
}

/// The core the real-time threads are pinned to: the highest-numbered core this process may run
/// on, when it may run on at least two (else `None`: nothing to keep apart).
pub fn rt_core() -> Option<usize> {
    let cores = os::allowed_cores();
    (cores.len() >= 2).then(|| cores.last().copied()).flatten()
}

/// Pins the calling thread to [`rt_core`]. False when there is no such core, pinning is off, or
/// the OS refused.
pub fn pin_to_rt_core() -> bool {
    match rt_core() {
        Some(c) if pinning_on() => os::set_affinity(Some(&[c])),
        _ => false,
    }
}

/// Keeps the calling thread, and the threads it creates from now on, off [`rt_core`] (the
/// viewer's UI thread, before the window and its rasteriser start). False when there is no such
/// core, pinning is off, or the OS refused.
pub fn avoid_rt_core() -> bool {
    let Some(rt) = rt_core() else {
        return false;
    };
    if !pinning_on() {
        return false;
    }
    let others: Vec<usize> = os::allowed_cores()
        .into_iter()
        .filter(|c| *c != rt)
        .collect();
    !others.is_empty() && os::set_affinity(Some(&others))
}

#[cfg(target_os = "linux")]
mod os {
    use super::RealtimeStatus;
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id,
    };

    pub fn set_fifo(priority: u8, lock_memory: bool) -> RealtimeStatus {
        let value = match ThreadPriorityValue::try_from(priority.clamp(1, 99)) {
            Ok(v) => v,
            Err(e) => {
                return RealtimeStatus::Refused {
                    reason: format!("priority {priority}: {e}"),
                };
            }
        };
        let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
        match set_thread_priority_and_policy(
            thread_native_id(),
            ThreadPriority::Crossplatform(value),
            policy,
        ) {
            Ok(()) => RealtimeStatus::Granted {
                priority,
                memory_locked: lock_memory && lock_all(),
            },
            Err(e) => RealtimeStatus::Refused {
                reason: format!("{e:?}"),
            },
        }
    }

    /// Back to `SCHED_OTHER` at the default priority (best effort).
    pub fn set_normal() {
        let _ = set_thread_priority_and_policy(
            thread_native_id(),
            ThreadPriority::Crossplatform(ThreadPriorityValue::try_from(0u8).unwrap_or_default()),
            ThreadSchedulePolicy::Normal(thread_priority::NormalThreadSchedulePolicy::Other),
        );
    }

    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`; false if refused (an unprivileged user's memlock
    /// limit is usually 8 MiB).
    fn lock_all() -> bool {
        // SAFETY: mlockall takes flags only and changes no Rust-visible state.
        unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) == 0 }
    }

    /// The cores the process was started on (its affinity mask at the first call), ascending.
    pub fn allowed_cores() -> Vec<usize> {
        static START: std::sync::OnceLock<Vec<usize>> = std::sync::OnceLock::new();
        START
            .get_or_init(|| {
                // SAFETY: a zeroed cpu_set_t is a valid empty set; sched_getaffinity writes at
                // most size_of::<cpu_set_t>() bytes into it.
                unsafe {
                    let mut set: libc::cpu_set_t = std::mem::zeroed();
                    if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set)
                        != 0
                    {
                        return Vec::new();
                    }
                    (0..libc::CPU_SETSIZE as usize)
                        .filter(|&c| libc::CPU_ISSET(c, &set))
                        .collect()
                }
            })
            .clone()
    }

    /// Sets the calling thread's affinity to `cores`, or back to all allowed cores for `None`.
    pub fn set_affinity(cores: Option<&[usize]>) -> bool {
        let all = allowed_cores();
        let cores = cores.unwrap_or(&all);
        if cores.is_empty() {
            return false;
        }
        // SAFETY: as above; CPU_SET only writes inside the set for c < CPU_SETSIZE.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            for &c in cores {
                if c < libc::CPU_SETSIZE as usize {
                    libc::CPU_SET(c, &mut set);
                }
            }
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
        }
    }
}

#[cfg(not(target_os = "linux"))]
mod os {
    use super::RealtimeStatus;

    pub fn set_fifo(_priority: u8, _lock_memory: bool) -> RealtimeStatus {
        RealtimeStatus::Off
    }

    pub fn set_normal() {}

    pub fn allowed_cores() -> Vec<usize> {
        Vec::new()
    }

    pub fn set_affinity(_cores: Option<&[usize]>) -> bool {
        false
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    /// The calling thread's cores, read back from the OS.
    fn my_cores() -> Vec<usize> {
        // SAFETY: as in `os::allowed_cores`.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            assert_eq!(
                libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set),
                0
            );
            (0..libc::CPU_SETSIZE as usize)
                .filter(|&c| libc::CPU_ISSET(c, &set))
                .collect()
        }
    }

    #[test]
    fn the_rt_core_is_the_last_allowed_one_and_the_ui_keeps_off_it() {
        // In a thread of its own: affinity is per thread.
        std::thread::spawn(|| {
            let all = os::allowed_cores();
            match rt_core() {
                None => assert!(all.len() < 2, "{all:?}"),
                Some(rt) => {
                    assert_eq!(Some(&rt), all.last());
                    if pinning_on() {
                        assert!(pin_to_rt_core());
                        assert_eq!(my_cores(), vec![rt]);
                        assert!(avoid_rt_core());
                        let mine = my_cores();
                        assert!(!mine.contains(&rt) && !mine.is_empty(), "{mine:?}");
                        assert!(os::set_affinity(None));
                        assert_eq!(my_cores(), all);
                    }
                }
            }
        })
        .join()
        .expect("the probe thread");
    }
}
