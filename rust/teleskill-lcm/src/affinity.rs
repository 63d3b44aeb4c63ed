//! CPU affinity of the publisher threads (Linux `pthread_setaffinity_np`).
//!
//! Handing a message to a publisher thread on *another* core costs the control thread the
//! round trip of the message's cache lines (measured in BENCHMARKS.md: with both threads on one
//! core a `robot_state_t` push added 0.4–0.7× the time it added across cores). A real-time loop
//! that sleeps between cycles (libfranka blocks in its read) leaves most of its core idle, so a
//! publisher thread pinned to that core at normal priority runs in those gaps and is preempted by
//! the SCHED_FIFO control thread whenever that wakes.

use std::os::unix::thread::JoinHandleExt;
use std::thread::JoinHandle;

/// The CPU the calling thread runs on now (`sched_getcpu`), if the kernel tells.
pub fn current_cpu() -> Option<usize> {
    // SAFETY: sched_getcpu takes no arguments and only returns a number or −1.
    let c = unsafe { libc::sched_getcpu() };
    (c >= 0).then_some(c as usize)
}

/// The one-CPU set {`cpu`}, or why there is none.
fn single_cpu(cpu: usize) -> Result<libc::cpu_set_t, String> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(format!("CPU {cpu}: beyond CPU_SETSIZE ({})", libc::CPU_SETSIZE));
    }
    // SAFETY: cpu_set_t is plain data (all-zero is the empty set); CPU_SET writes inside it for
    // cpu < CPU_SETSIZE (checked above).
    Ok(unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        set
    })
}

/// Pins a publisher's thread (`None`: it has stopped) to CPU `cpu` (`None`: the calling
/// thread's current CPU). Returns the CPU; errors name the CPU and the OS error, and nothing
/// changes on error.
pub fn pin<T>(thread: Option<&JoinHandle<T>>, cpu: Option<usize>) -> Result<usize, String> {
    let handle = thread.ok_or("the publisher thread has stopped")?;
    let cpu = match cpu {
        Some(c) => c,
        None => current_cpu().ok_or("sched_getcpu failed: the calling thread's CPU is unknown")?,
    };
    let set = single_cpu(cpu)?;
    // SAFETY: the pthread_t comes from a JoinHandle that is alive, so the thread has not been
    // joined or detached; `set` is a valid cpu_set_t of the size passed.
    let rc = unsafe { libc::pthread_setaffinity_np(handle.as_pthread_t(), std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if rc != 0 {
        return Err(format!("CPU {cpu}: pthread_setaffinity_np: {}", std::io::Error::from_raw_os_error(rc)));
    }
    Ok(cpu)
}

/// Pins the calling thread to CPU `cpu` (`sched_setaffinity`).
pub fn pin_current(cpu: usize) -> Result<(), String> {
    let set = single_cpu(cpu)?;
    // SAFETY: pid 0 is the calling thread; `set` is a valid cpu_set_t of the size passed.
    if unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) } != 0 {
        return Err(format!("CPU {cpu}: sched_setaffinity: {}", std::io::Error::last_os_error()));
    }
    Ok(())
}
