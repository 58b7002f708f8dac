use anyhow::Result;
use hpgr_bridge::bench::dense_bed;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let steps: u64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(2000);
    let threads: usize = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(1);
    let bed = dense_bed::read_bed()?;
    let r = dense_bed::run_project(&bed, steps, threads)?;
    println!("{r:?} {:.4e} particle-steps/s", r.particle_steps_per_s());
    Ok(())
}
