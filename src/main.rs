//! The `mmevo` binary: parses arguments and hands off to `mmevo::cli`.

fn main() {
    std::process::exit(mmevo::cli::main());
}
