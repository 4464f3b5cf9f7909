// replica_ingest — many concurrent flights pushed as fast as flow control allows through one
// address (a server, or nginx in front of several), each on a connection of its own.
//
//   replica_ingest ADDRESS FLIGHTS [PASSES]   (PASSES: 300 s flights, default 1)
//
// Prints one line: flights, samples, seconds, aggregate samples/s, and the p50/p99 time a flight
// took. Run by bench/replica_bench.py against 1 and 2 replicas in the same run.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "bench/load_common.h"

int main(int argc, char** argv) {
  using namespace starref;
  if (argc < 3) {
    std::fprintf(stderr, "usage: replica_ingest ADDRESS FLIGHTS [PASSES]\n");
    return 2;
  }
  const std::string address = argv[1];
  const int flights = std::max(1, std::atoi(argv[2]));
  const int passes = IntArg(argc, argv, 3, 1);
  const IngestLoad load = MakeIngestLoad(passes);
  std::vector<double> seconds(flights);
  std::vector<std::thread> threads;
  const auto start = Clock::now();
  for (int f = 0; f < flights; ++f) {
    threads.emplace_back([&, f] {
      grpc::ChannelArguments a;
      a.SetInt("grpc.use_local_subchannel_pool", 1);  // a connection of its own
      auto stub =
          v1::StarrefService::NewStub(grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), a));
      seconds[f] = Stream(stub.get(), NewSession(stub.get(), 10), load.batches);
    });
  }
  for (std::thread& t : threads) t.join();
  const double total = std::chrono::duration<double>(Clock::now() - start).count();
  std::sort(seconds.begin(), seconds.end());
  std::printf("flights %d samples %.0f seconds %.3f samples/s %.0f flight p50 %.3f s p99 %.3f s\n", flights,
              load.samples * flights, total, load.samples * flights / total, Percentile(seconds, 0.5),
              Percentile(seconds, 0.99));
  return 0;
}
