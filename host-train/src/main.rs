use clap::Parser;

fn main() {
    let cli = host_train::cli::Cli::parse();
    if let Err(e) = host_train::cli::run(cli) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
