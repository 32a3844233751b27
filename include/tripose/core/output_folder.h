// Output folders that are written as a whole and by one process at a time.
//
// FolderLock: an exclusive (or, for cooperating shards, shared) flock() on
// "<parent>/.<name>.lock". A second process that writes the same folder gets
// an Error at once naming the holder's pid and command. The kernel drops
// the lock when the holder exits, killed or not.
//
// StagedFolder: a command writes its whole result into the staging folder
// "<parent>/.<name>.staging.<pid>" and Commit() swaps it with the old folder
// in one rename (renameat2 RENAME_EXCHANGE), so that readers see either the
// old complete result or the new complete one, never a mix. A killed run
// leaves only its staging folder, which the next run into the same folder
// removes. An existing folder that does not hold this command's marker file
// (say triangulation.json) and is not empty is refused, so that a wrong
// --out never replaces a user's folder.
#pragma once

#include <cstdint>
#include <string>

namespace tripose {

class FolderLock {
 public:
  enum class Mode { kExclusive, kShared };
  // `dir` is the folder to protect; it need not exist (its parent is created).
  // `command` names the writer in the holder record and in errors.
  FolderLock(const std::string& dir, const std::string& command, Mode mode = Mode::kExclusive);
  ~FolderLock();
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;

  const std::string& lock_path() const { return lock_path_; }

 private:
  int fd_ = -1;
  Mode mode_;
  std::string lock_path_;
};

// The absolute, normal form of an output folder path without a trailing '/';
// throws when it is empty or the file-system root.
std::string NormalOutputFolder(const std::string& dir, const std::string& what);

// Removes WriteFileAtomic's leftovers ("*.tmp.<digits>") under `dir`, whose
// writers are gone (the caller holds the folder's lock). Returns the count.
int64_t RemoveStaleTempFiles(const std::string& dir);

// For a single output file: removes the temp files that killed runs of
// another process left beside it ("<file>.tmp.<pid>" of WriteFileAtomic and
// "<stem>.tmp.<pid><ext>" of the video writer) when that process no longer
// runs. Returns the count.
int64_t RemoveStaleTempSiblings(const std::string& file_path);

class StagedFolder {
 public:
  // `marker`: the file a complete result of `command` always holds.
  StagedFolder(const std::string& final_dir, const std::string& command, const std::string& marker);
  ~StagedFolder();  // not committed: the staging folder is removed
  StagedFolder(const StagedFolder&) = delete;
  StagedFolder& operator=(const StagedFolder&) = delete;

  // Where to write.
  const std::string& path() const { return staging_; }
  const std::string& final_path() const { return final_; }
  // Stale staging folders and temp files of killed runs removed at the start.
  int64_t stale_removed() const { return stale_removed_; }

  // Replaces the final folder by the staging folder, atomically.
  void Commit();

 private:
  std::string final_, staging_;
  FolderLock lock_;
  int64_t stale_removed_ = 0;
  bool committed_ = false;
};

}  // namespace tripose
