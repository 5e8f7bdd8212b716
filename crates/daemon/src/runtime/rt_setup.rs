//! The loop thread's real-time set-up: SCHED_FIFO, `mlockall` and CPU
//! pinning. Each is asked of the system at start; one it refuses (no
//! CAP_SYS_NICE, a CPU that does not exist, a memory-lock limit) is a
//! warning with the reason, and the loop runs without it.

use crate::daemon_config::RealtimeSection;

/// What the set-up got.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RtReport {
    /// SCHED_FIFO at this priority.
    pub fifo_priority: Option<u8>,
    /// Memory locked.
    pub memory_locked: bool,
    /// Pinned to this CPU.
    pub cpu: Option<usize>,
    /// What was refused, and why.
    pub warnings: Vec<String>,
}

fn os_error() -> std::io::Error {
    std::io::Error::last_os_error()
}

/// Applies `settings` to the calling thread (and the process, for
/// `mlockall`). Never fails: refusals are in the report's warnings.
pub fn apply(settings: &RealtimeSection) -> RtReport {
    let mut report = RtReport::default();
    // The kernel may wake a normal thread's timed sleep up to its timer
    // slack late (50 µs by default), which would eat the spin before each
    // deadline; 1 ns asks for none (SCHED_FIFO threads have none anyway).
    // SAFETY: PR_SET_TIMERSLACK takes an integer argument and touches only
    // the calling thread.
    if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) } != 0 {
        report
            .warnings
            .push(format!("PR_SET_TIMERSLACK refused ({})", os_error()));
    }
    if settings.priority > 0 {
        let param = libc::sched_param {
            sched_priority: i32::from(settings.priority),
        };
        // SAFETY: sched_setscheduler reads the sched_param it is given; pid 0
        // is the calling thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            report.fifo_priority = Some(settings.priority);
        } else {
            report.warnings.push(format!(
                "SCHED_FIFO priority {} refused ({}); the loop runs under the normal scheduler",
                settings.priority,
                os_error()
            ));
        }
    }
    if settings.mlockall {
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            report.memory_locked = true;
        } else {
            report.warnings.push(format!(
                "mlockall refused ({}); a page fault can stall a tick (raise `ulimit -l` or grant CAP_IPC_LOCK)",
                os_error()
            ));
        }
    }
    if let Some(cpu) = settings.cpu {
        // SAFETY: cpu_set_t is plain data; CPU_ZERO/CPU_SET write within it
        // (cpu < CPU_SETSIZE is checked by the config), and
        // sched_setaffinity reads it.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_ZERO(&mut set);
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 {
            report.cpu = Some(cpu);
        } else {
            report.warnings.push(format!(
                "pinning the loop to CPU {cpu} refused ({}); it runs on any CPU",
                os_error()
            ));
        }
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refused_setting_is_a_warning_not_a_failure() {
        // CPU 1023 exists on no machine that runs these tests.
        let r = apply(&RealtimeSection {
            priority: 0,
            cpu: Some(1023),
            mlockall: false,
            spin_us: 0,
        });
        assert_eq!(r.cpu, None);
        assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
        assert!(r.warnings[0].contains("CPU 1023"), "{:?}", r.warnings);
    }

    #[test]
    fn pinning_to_cpu_0_works() {
        let settings = RealtimeSection {
            priority: 0,
            cpu: Some(0),
            mlockall: false,
            spin_us: 0,
        };
        let r = std::thread::spawn(move || apply(&settings)).join().unwrap();
        assert_eq!(r.cpu, Some(0), "{:?}", r.warnings);
    }
}
