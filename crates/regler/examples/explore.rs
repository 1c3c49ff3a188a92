use regler::*;
use regler::kinematics::*;
use nalgebra::Vector6;
fn main() {
    let m = Model::kr500();
    let t = Task::five_d();
    let l = regler::limits::JointLimits::of(&m);
    let s = regler::limits::shape(&l, &m.centres(), &Vector6::zeros(), &Vector6::new(10.0,5.0,0.0,0.0,0.0,0.0), 0.004);
    println!("{:?}", s);
    for tr in [trajectory::Trajectory::eq10(), trajectory::Trajectory::eq12()] {
        for k in 0..10 {
            let x = tr.sample(k as f64).0;
            match ik::start_configuration(&m, &t, &x, None) {
                Ok(q) => {
                    let f = forward(&m, &q);
                    let d = objective::gram_det(&t.jacobian(&f), 5);
                    let p = objective::limit_product(&m, &q).0;
                    println!("t={k} q={:?} D={d:.4} P={p:.5}", q.map(|v| v.to_degrees()).as_slice().iter().map(|v| format!("{v:.1}")).collect::<Vec<_>>());
                }
                Err(e) => println!("t={k} {e}"),
            }
        }
    }
    let q = m.centres();
    let f = forward(&m, &q);
    println!("centre pose {:?} D5={}", tool_pose(&f), objective::gram_det(&t.jacobian(&f), 5));
}
