fn main() -> std::process::ExitCode {
    multicon::cli::main()
}
