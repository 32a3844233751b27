// Where this process sits in a group of cooperating processes: the
// environment contract of torchrun / torch.distributed, shared by
// data-parallel training (learn/distributed.h) and sharded triangulation.
//
//   RANK         this process's index in the group, [0, WORLD_SIZE)
//   WORLD_SIZE   number of processes (all machines together)
//   LOCAL_RANK   index on this machine (picks the GPU with --device cuda)
//   MASTER_ADDR  host of rank 0, which serves the rendezvous store (TCPStore)
//   MASTER_PORT  its TCP port
//
// With none of them set the process is alone (rank 0 of 1). RANK and
// WORLD_SIZE come together; MASTER_ADDR / MASTER_PORT are needed only when
// WORLD_SIZE > 1 (defaults 127.0.0.1 / 29500 as in torch.distributed).
#pragma once

#include <string>

namespace tripose {

struct DistributedEnv {
  int rank = 0;                           // [0, world_size)
  int world_size = 1;                     // processes in the group, >= 1
  int local_rank = 0;                     // index on this machine, >= 0
  std::string master_addr = "127.0.0.1";  // host name or address of rank 0
  int master_port = 29500;                // TCP port of the rendezvous store, [1, 65535]
  bool from_environment = false;          // RANK / WORLD_SIZE were set

  bool parallel() const { return world_size > 1; }
  bool is_main() const { return rank == 0; }
  void Check() const;               // throws Error naming the variable on a bad value
  std::string BriefReport() const;  // "rank 1/2 (local 1), store 127.0.0.1:29500"

  // Reads the variables above. Throws Error on a malformed or inconsistent
  // value ("RANK=3 but WORLD_SIZE=2"), or when only one of RANK and
  // WORLD_SIZE is set.
  static DistributedEnv FromEnvironment();
};

// "i/N" (0 <= i < N) as used by `--shard`: throws Error otherwise.
void ParseShard(const std::string& text, int* index, int* count, const std::string& where);

}  // namespace tripose
