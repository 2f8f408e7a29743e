//! The `testbed` command.

use std::process::ExitCode;

fn main() -> ExitCode {
    eprintln!(
        "testbed: the closed-loop experiment is not implemented yet.\n\
         When it lands, running `testbed` with no arguments will drive the simulated 1:10 car\n\
         with the camera in the loop on the seed scenarios (single-lane road, lane change),\n\
         compare MPC against PID and write a report to ./testbed-out/.\n\
         Until then no results are produced."
    );
    ExitCode::from(2)
}
