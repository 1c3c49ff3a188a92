// FK + frame Jacobian with Pinocchio's C++ API, timed the way `cargo bench -p regler --bench
// fk_loop` times regler's: the same configurations file, the same loop.
//
// Built by python/bench/pinocchio_bench.py against the `pin` wheel's headers and libraries.
// Usage: pinocchio_fkj MODEL.urdf FRAME CONFIGS.txt REPEATS
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <vector>

int main(int argc, char** argv) {
    if (argc != 5) {
        std::fprintf(stderr, "usage: %s MODEL.urdf FRAME CONFIGS.txt REPEATS\n", argv[0]);
        return 2;
    }
    pinocchio::Model model;
    pinocchio::urdf::buildModel(argv[1], model);
    pinocchio::Data data(model);
    const auto fid = model.getFrameId(argv[2]);
    std::ifstream in(argv[3]);
    std::vector<Eigen::VectorXd> qs;
    for (;;) {
        Eigen::VectorXd q(model.nq);
        for (int i = 0; i < model.nq; ++i) in >> q[i];
        if (!in) break;
        qs.push_back(q);
    }
    const int repeats = std::atoi(argv[4]);
    Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, model.nv);
    double sink = 0;
    auto t0 = std::chrono::steady_clock::now();
    for (int r = 0; r < repeats; ++r) {
        for (const auto& q : qs) {
            J.setZero();
            pinocchio::computeFrameJacobian(model, data, q, fid, pinocchio::LOCAL_WORLD_ALIGNED, J);
            sink += J(0, 0) + data.oMf[fid].translation()[0];
        }
    }
    auto t1 = std::chrono::steady_clock::now();
    const double ns = std::chrono::duration<double, std::nano>(t1 - t0).count() / (double(repeats) * qs.size());
    std::printf("%.1f ns per computeFrameJacobian (checksum %.6f)\n", ns, sink);
    return 0;
}
