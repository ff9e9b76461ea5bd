//! SIGINT and SIGTERM: remove the temporaries of the outputs being written
//! ([`piezo_io::atomic::remove_temporaries`]), then die of the signal as a command-line
//! tool does (the shell sees 130 for SIGINT, 143 for SIGTERM). The handler itself only
//! writes the signal's number into a pipe (the one thing a handler may safely do); a
//! thread waiting on the pipe does the cleaning, in ordinary code.

#[cfg(unix)]
mod unix {
    use std::sync::atomic::{AtomicI32, Ordering};

    static PIPE_WRITE: AtomicI32 = AtomicI32::new(-1);

    extern "C" fn on_signal(sig: libc::c_int) {
        let b = sig as u8;
        // SAFETY: write(2) is async-signal-safe; the fd is the pipe's write end, open
        // for the life of the process.
        unsafe {
            libc::write(
                PIPE_WRITE.load(Ordering::Relaxed),
                (&b as *const u8).cast(),
                1,
            );
        }
    }

    pub fn install() {
        let mut fds = [0 as libc::c_int; 2];
        // SAFETY: pipe(2) fills the two fds of the array it is given.
        if unsafe { libc::pipe(fds.as_mut_ptr()) } != 0 {
            return;
        }
        PIPE_WRITE.store(fds[1], Ordering::Relaxed);
        let read_end = fds[0];
        std::thread::spawn(move || {
            let mut b = 0u8;
            loop {
                // SAFETY: reading one byte into a live local from the pipe's read end.
                let n = unsafe { libc::read(read_end, (&mut b as *mut u8).cast(), 1) };
                if n == 1 {
                    break;
                }
                if n < 0
                    && std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted
                {
                    continue;
                }
                return;
            }
            piezo_io::atomic::remove_temporaries();
            let sig = libc::c_int::from(b);
            // SAFETY: restoring the default disposition and raising the signal again
            // ends the process with that signal's status.
            unsafe {
                libc::signal(sig, libc::SIG_DFL);
                libc::raise(sig);
            }
            std::process::exit(128 + sig);
        });
        let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        // SAFETY: installing a handler that only writes to a pipe.
        unsafe {
            libc::signal(libc::SIGINT, handler);
            libc::signal(libc::SIGTERM, handler);
        }
    }
}

/// Install the handlers (once, at start-up).
pub fn install() {
    #[cfg(unix)]
    unix::install();
}
