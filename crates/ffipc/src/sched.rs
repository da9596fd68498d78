//! The scheduler of the bus's real-time threads (the daemon's RT loop, the simulator's bus
//! loop): SCHED_FIFO where the user may have it (root, or a non-zero `RLIMIT_RTPRIO`), and
//! CPU pinning.

use std::io;

/// The highest SCHED_FIFO priority the calling process may ask for: 99 for root, the soft
/// `RLIMIT_RTPRIO` otherwise (0: none).
pub fn fifo_priority_allowed() -> i32 {
    // SAFETY: geteuid(2) has no preconditions.
    if unsafe { libc::geteuid() } == 0 {
        return 99;
    }
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit(2) writes the struct we pass.
    if unsafe { libc::getrlimit(libc::RLIMIT_RTPRIO, &mut lim) } != 0 {
        return 0;
    }
    lim.rlim_cur.min(99) as i32
}

/// Puts the calling thread on SCHED_FIFO at `priority` (1..=99).
pub fn set_fifo(priority: i32) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: sched_setscheduler(2) on the calling thread with a valid parameter.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

/// The calling thread's SCHED_FIFO priority, 0 when it runs on another policy.
pub fn current_fifo_priority() -> u32 {
    // SAFETY: sched_getscheduler(2) and sched_getparam(2) on the calling thread.
    unsafe {
        if libc::sched_getscheduler(0) != libc::SCHED_FIFO {
            return 0;
        }
        let mut param = libc::sched_param { sched_priority: 0 };
        if libc::sched_getparam(0, &mut param) != 0 {
            return 0;
        }
        param.sched_priority.max(0) as u32
    }
}

/// Pins the calling thread to `cpu`.
pub fn pin_to_cpu(cpu: usize) -> io::Result<()> {
    // SAFETY: a zeroed cpu_set_t is valid; CPU_SET and sched_setaffinity(2) on the calling
    // thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(io::Error::last_os_error());
        }
    }
    Ok(())
}

/// SCHED_FIFO at `priority` (0: leave the scheduler) and the CPU (`None`: any) for the calling
/// thread, one warning on stderr, prefixed with `who`, for what is not permitted. Returns the
/// SCHED_FIFO priority the thread now has (0: the normal scheduler).
pub fn setup_rt_thread(who: &str, priority: i32, cpu: Option<usize>) -> u32 {
    if priority > 0 {
        if let Err(e) = set_fifo(priority) {
            eprintln!(
                "{who}: warning: SCHED_FIFO priority {priority} not permitted ({e}); the RT thread runs on the normal scheduler"
            );
        }
    }
    if let Some(cpu) = cpu {
        if let Err(e) = pin_to_cpu(cpu) {
            eprintln!("{who}: warning: cannot pin the RT thread to CPU {cpu} ({e})");
        }
    }
    current_fifo_priority()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thread_reports_the_scheduler_it_got() {
        std::thread::spawn(|| {
            let allowed = fifo_priority_allowed();
            let got = setup_rt_thread("test", allowed.min(10), None);
            if allowed > 0 {
                assert_eq!(got, allowed.min(10) as u32);
            } else {
                assert_eq!(got, 0);
            }
        })
        .join()
        .unwrap();
        assert_eq!(current_fifo_priority(), 0, "the test thread is unchanged");
    }
}
