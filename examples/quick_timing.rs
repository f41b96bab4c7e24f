use quarter_car_air_suspension::model::Model;
fn main() {
    let mut m = Model::new();
    m.setup_experiment(0.0, Some(200.0));
    m.initialize().unwrap();
    let t = std::time::Instant::now();
    let n = 200_000;
    for _ in 0..n {
        m.do_step(1e-3).unwrap();
    }
    println!(
        "{:.1} ns per doStep(1 ms)",
        t.elapsed().as_nanos() as f64 / n as f64
    );
}
