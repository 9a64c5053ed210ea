#pragma once
// File-system helpers: whole-file reads that refuse non-regular files, writes through a
// temporary name. Output folders are core/output_dir.h.
#include <cstddef>
#include <string>

#include "core/options.h"

namespace cmx {


/// Throws naming the file unless `path` is an existing regular file (a FIFO, device or folder in
/// place of an input would block or mislead every reader).
void RequireRegularFile(const std::string& path);
/// Reads a whole JSON file; throws naming the file on missing or malformed content and on a key
/// that appears twice in one object.
Json ReadJsonFile(const std::string& path);
/// Writes JSON (pretty, 2 spaces) via a temporary file + rename.
void WriteJsonFile(const std::string& path, const Json& json);
/// Writes text via a temporary file + rename; a failed write, flush or close throws naming the
/// file and leaves nothing at `path`.
void WriteTextFile(const std::string& path, const std::string& text);
/// The same for bytes.
void WriteBinaryFile(const std::string& path, const void* data, size_t size);
/// The same for `head` followed by the bytes (a header before data too large to copy).
void WriteBinaryFile(const std::string& path, const std::string& head, const void* data, size_t size);
std::string ReadTextFile(const std::string& path);
bool PathExists(const std::string& path);
bool IsDirectory(const std::string& path);

}  // namespace cmx
