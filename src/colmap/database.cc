// The COLMAP feature database (SQLite, schema of COLMAP 3.8). Reads go through a connection
// opened with the URI `file:PATH?mode=ro`, which never writes (no journal, no -shm file), so it
// works in read-only folders. Blob layouts: cameras.params = doubles; keypoints.data = rows x cols
// float32; descriptors.data = rows x 128 uint8.
#include "colmap/database.h"

#include <sqlite3.h>

#include <cstring>
#include <filesystem>
#include <limits>

#include "colmap/reconstruction_io.h"

namespace cpfloc::colmap {
namespace {

// COLMAP 3.8's CREATE statements, spelled as SQLite stores them in a database COLMAP created
// (compare `sqlite3 database.db .schema`), so tools that diff schemas see no difference.
constexpr const char* kSchema[] = {
    "CREATE TABLE cameras   (camera_id            INTEGER  PRIMARY KEY AUTOINCREMENT  NOT NULL,"
    "    model                INTEGER                             NOT NULL,"
    "    width                INTEGER                             NOT NULL,"
    "    height               INTEGER                             NOT NULL,"
    "    params               BLOB,"
    "    prior_focal_length   INTEGER                             NOT NULL)",
    "CREATE TABLE images   (image_id   INTEGER  PRIMARY KEY AUTOINCREMENT  NOT NULL,"
    "    name       TEXT                                NOT NULL UNIQUE,"
    "    camera_id  INTEGER                             NOT NULL,"
    "    prior_qw   REAL,    prior_qx   REAL,    prior_qy   REAL,    prior_qz   REAL,"
    "    prior_tx   REAL,    prior_ty   REAL,    prior_tz   REAL,"
    "CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < 2147483647),"
    "FOREIGN KEY(camera_id) REFERENCES cameras(camera_id))",
    "CREATE TABLE keypoints   (image_id  INTEGER  PRIMARY KEY  NOT NULL,"
    "    rows      INTEGER               NOT NULL,"
    "    cols      INTEGER               NOT NULL,"
    "    data      BLOB,"
    "FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE)",
    "CREATE TABLE descriptors   (image_id  INTEGER  PRIMARY KEY  NOT NULL,"
    "    rows      INTEGER               NOT NULL,"
    "    cols      INTEGER               NOT NULL,"
    "    data      BLOB,"
    "FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE)",
    "CREATE TABLE matches   (pair_id  INTEGER  PRIMARY KEY  NOT NULL,"
    "    rows     INTEGER               NOT NULL,"
    "    cols     INTEGER               NOT NULL,"
    "    data     BLOB)",
    "CREATE TABLE two_view_geometries   (pair_id  INTEGER  PRIMARY KEY  NOT NULL,"
    "    rows     INTEGER               NOT NULL,"
    "    cols     INTEGER               NOT NULL,"
    "    data     BLOB,"
    "    config   INTEGER               NOT NULL,"
    "    F        BLOB,    E        BLOB,    H        BLOB,    qvec     BLOB,    tvec     BLOB)",
    "CREATE UNIQUE INDEX index_name ON images(name)",
};
// COLMAP 3.8 stamps its version into user_version.
constexpr int kUserVersion = 3800;
constexpr int kDescriptorCols = 128;

// RAII prepared statement.
class Statement {
 public:
  Statement() = default;
  ~Statement() { sqlite3_finalize(statement_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  sqlite3_stmt** out() { return &statement_; }
  sqlite3_stmt* get() const { return statement_; }

 private:
  sqlite3_stmt* statement_ = nullptr;
};

std::string SqliteMessage(sqlite3* db) {
  return db != nullptr ? sqlite3_errmsg(db) : "out of memory";
}

// Percent-escapes the characters that end or escape a URI path ('?', '#', '%').
std::string ReadOnlyUri(const std::string& path) {
  std::string uri = path.size() > 0 && path[0] == '/' ? "file://" : "file:";
  for (const char c : path) {
    switch (c) {
      case '%':
        uri += "%25";
        break;
      case '?':
        uri += "%3f";
        break;
      case '#':
        uri += "%23";
        break;
      default:
        uri += c;
    }
  }
  return uri + "?mode=ro";
}

// Reads a blob of `count` values of T; the caller has checked the byte count.
template <typename T>
void CopyBlob(sqlite3_stmt* statement, int column, size_t count, std::vector<T>* values) {
  values->resize(count);
  if (count > 0)
    std::memcpy(values->data(), sqlite3_column_blob(statement, column), count * sizeof(T));
}

// Selects the (rows, cols, data) row of image_id in a keypoints / descriptors table; `where`
// names the file, table and image for every error message.
Status SelectFeatureRow(sqlite3* db, const std::string& where, const char* table,
                        uint32_t image_id, Statement* statement, int64_t* rows, int64_t* cols) {
  const std::string sql = std::string("SELECT rows, cols, data FROM ") + table + " WHERE image_id=?";
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, statement->out(), nullptr) != SQLITE_OK) {
    return InternalError(where + ": " + SqliteMessage(db));
  }
  sqlite3_bind_int64(statement->get(), 1, image_id);
  const int rc = sqlite3_step(statement->get());
  if (rc == SQLITE_DONE) return NotFoundError(where + ": no row");
  if (rc != SQLITE_ROW) return InternalError(where + ": " + SqliteMessage(db));
  *rows = sqlite3_column_int64(statement->get(), 0);
  *cols = sqlite3_column_int64(statement->get(), 1);
  if (*rows < 0 || *rows > std::numeric_limits<uint32_t>::max()) {
    return InvalidArgumentError(where + ": rows " + std::to_string(*rows) + " out of range");
  }
  return Status::Ok();
}

}  // namespace

StatusOr<std::unique_ptr<FeatureDatabase>> FeatureDatabase::OpenReadOnly(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    return NotFoundError("feature database '" + path + "' does not exist");
  }
  if (!std::filesystem::is_regular_file(path, ec)) {
    return FailedPreconditionError("feature database '" + path + "' is not a regular file");
  }
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(ReadOnlyUri(path).c_str(), &db,
                                 SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, nullptr);
  std::unique_ptr<FeatureDatabase> database(new FeatureDatabase(path, db));  // closes db on error
  if (rc != SQLITE_OK) {
    return FailedPreconditionError("cannot open feature database '" + path +
                                   "': " + SqliteMessage(db));
  }
  sqlite3_busy_timeout(db, 5000);
  // A file that is not SQLite only fails at the first query; check the tables COLMAP needs.
  for (const char* table : {"cameras", "images", "keypoints", "descriptors"}) {
    Statement statement;
    if (sqlite3_prepare_v2(db, "SELECT count(*) FROM sqlite_master WHERE type='table' AND name=?",
                           -1, statement.out(), nullptr) != SQLITE_OK) {
      return FailedPreconditionError("'" + path +
                                     "' is not a readable SQLite database: " + SqliteMessage(db));
    }
    sqlite3_bind_text(statement.get(), 1, table, -1, SQLITE_STATIC);
    if (sqlite3_step(statement.get()) != SQLITE_ROW) {
      return FailedPreconditionError("'" + path +
                                     "' is not a readable SQLite database: " + SqliteMessage(db));
    }
    if (sqlite3_column_int(statement.get(), 0) != 1) {
      return FailedPreconditionError(
          "'" + path + "' is not a COLMAP feature database: it has no table '" + table + "'");
    }
  }
  return database;
}

StatusOr<std::unique_ptr<FeatureDatabase>> FeatureDatabase::Create(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::exists(path, ec)) {
    return Status(StatusCode::kAlreadyExists, "feature database '" + path + "' already exists");
  }
  sqlite3* db = nullptr;
  const int rc =
      sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
  std::unique_ptr<FeatureDatabase> database(new FeatureDatabase(path, db));
  if (rc != SQLITE_OK) {
    return FailedPreconditionError("cannot create feature database '" + path +
                                   "': " + SqliteMessage(db));
  }
  database->writable_ = true;
  // Rollback journal, not WAL: readers then need no -shm/-wal files and read-only folders work.
  CPFLOC_RETURN_IF_ERROR(
      database->Execute("PRAGMA journal_mode=DELETE", "setting the journal mode"));
  CPFLOC_RETURN_IF_ERROR(database->BeginTransaction());
  for (const char* sql : kSchema)
    CPFLOC_RETURN_IF_ERROR(database->Execute(sql, "creating the schema"));
  const std::string version = "PRAGMA user_version=" + std::to_string(kUserVersion);
  CPFLOC_RETURN_IF_ERROR(database->Execute(version.c_str(), "setting user_version"));
  CPFLOC_RETURN_IF_ERROR(database->CommitTransaction());
  return database;
}

FeatureDatabase::~FeatureDatabase() {
  if (db_ == nullptr) return;
  if (in_transaction_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
  sqlite3_close_v2(db_);
}

Status FeatureDatabase::Execute(const char* sql, const std::string& what) {
  char* error = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &error) != SQLITE_OK) {
    const std::string message = error != nullptr ? error : SqliteMessage(db_);
    sqlite3_free(error);
    return InternalError("feature database '" + path_ + "': " + what + " failed: " + message);
  }
  return Status::Ok();
}

Status FeatureDatabase::RequireWritable(const char* operation) const {
  if (writable_) return Status::Ok();
  return FailedPreconditionError(std::string(operation) + ": feature database '" + path_ +
                                 "' is open read-only (only databases from Create() are written)");
}

StatusOr<std::vector<Camera>> FeatureDatabase::ReadCameras() const {
  Statement statement;
  if (sqlite3_prepare_v2(
          db_, "SELECT camera_id, model, width, height, params FROM cameras ORDER BY camera_id", -1,
          statement.out(), nullptr) != SQLITE_OK) {
    return InternalError("feature database '" + path_ +
                         "': reading table cameras: " + SqliteMessage(db_));
  }
  std::vector<Camera> cameras;
  int rc;
  while ((rc = sqlite3_step(statement.get())) == SQLITE_ROW) {
    sqlite3_stmt* row = statement.get();
    const int64_t camera_id = sqlite3_column_int64(row, 0);
    const std::string where =
        "feature database '" + path_ + "', table cameras, camera_id " + std::to_string(camera_id);
    const int64_t width = sqlite3_column_int64(row, 2);
    const int64_t height = sqlite3_column_int64(row, 3);
    if (camera_id < 0 || camera_id > std::numeric_limits<uint32_t>::max() || width < 0 ||
        height < 0) {
      return InvalidArgumentError(where + ": camera_id, width or height out of range (" +
                                  std::to_string(width) + " x " + std::to_string(height) + ")");
    }
    auto model = CameraModelFromId(sqlite3_column_int64(row, 1));
    if (!model.ok()) return InvalidArgumentError(where + ": " + model.status().message());
    const size_t num_params = static_cast<size_t>(CameraModelNumParams(*model));
    const size_t bytes = static_cast<size_t>(sqlite3_column_bytes(row, 4));
    if (bytes != num_params * sizeof(double)) {
      return InvalidArgumentError(where + ": params blob has " + std::to_string(bytes) +
                                  " bytes, model " + CameraModelName(*model) + " needs " +
                                  std::to_string(num_params) + " doubles (" +
                                  std::to_string(num_params * sizeof(double)) + " bytes)");
    }
    Camera camera;
    camera.camera_id = static_cast<uint32_t>(camera_id);
    camera.model = *model;
    camera.width = static_cast<uint64_t>(width);
    camera.height = static_cast<uint64_t>(height);
    CopyBlob(row, 4, num_params, &camera.params);
    cameras.push_back(std::move(camera));
  }
  if (rc != SQLITE_DONE) {
    return InternalError("feature database '" + path_ +
                         "': reading table cameras: " + SqliteMessage(db_));
  }
  return cameras;
}

StatusOr<std::vector<DatabaseImage>> FeatureDatabase::ReadImages() const {
  Statement statement;
  if (sqlite3_prepare_v2(db_, "SELECT image_id, name, camera_id FROM images ORDER BY image_id", -1,
                         statement.out(), nullptr) != SQLITE_OK) {
    return InternalError("feature database '" + path_ +
                         "': reading table images: " + SqliteMessage(db_));
  }
  std::vector<DatabaseImage> images;
  int rc;
  while ((rc = sqlite3_step(statement.get())) == SQLITE_ROW) {
    sqlite3_stmt* row = statement.get();
    const int64_t image_id = sqlite3_column_int64(row, 0);
    const int64_t camera_id = sqlite3_column_int64(row, 2);
    const unsigned char* name = sqlite3_column_text(row, 1);
    if (image_id < 0 || image_id > std::numeric_limits<uint32_t>::max() || camera_id < 0 ||
        camera_id > std::numeric_limits<uint32_t>::max() || name == nullptr) {
      return InvalidArgumentError("feature database '" + path_ + "', table images, image_id " +
                                  std::to_string(image_id) + ": image_id or camera_id (" +
                                  std::to_string(camera_id) + ") out of range, or no name");
    }
    images.push_back({static_cast<uint32_t>(image_id), reinterpret_cast<const char*>(name),
                      static_cast<uint32_t>(camera_id)});
  }
  if (rc != SQLITE_DONE) {
    return InternalError("feature database '" + path_ +
                         "': reading table images: " + SqliteMessage(db_));
  }
  return images;
}

StatusOr<Keypoints> FeatureDatabase::ReadKeypoints(uint32_t image_id) const {
  const std::string where =
      "feature database '" + path_ + "', table keypoints, image_id " + std::to_string(image_id);
  Statement statement;
  int64_t rows = 0, cols = 0;
  CPFLOC_RETURN_IF_ERROR(SelectFeatureRow(db_, where, "keypoints", image_id, &statement, &rows, &cols));
  sqlite3_stmt* row = statement.get();
  if (cols != 2 && cols != 4 && cols != 6) {
    return InvalidArgumentError(
        where + ": cols " + std::to_string(cols) +
        " (expected 2, 4 or 6 floats per keypoint: x y [scale orientation | affine])");
  }
  const size_t expected = static_cast<size_t>(rows) * static_cast<size_t>(cols) * sizeof(float);
  const size_t bytes = static_cast<size_t>(sqlite3_column_bytes(row, 2));
  if (bytes != expected) {
    return InvalidArgumentError(where + ": data blob has " + std::to_string(bytes) +
                                " bytes, expected " + std::to_string(expected) + " (" +
                                std::to_string(rows) + " rows x " + std::to_string(cols) +
                                " float32)");
  }
  Keypoints keypoints;
  keypoints.num_keypoints = static_cast<uint32_t>(rows);
  keypoints.cols = static_cast<uint32_t>(cols);
  CopyBlob(row, 2, static_cast<size_t>(rows) * static_cast<size_t>(cols), &keypoints.data);
  return keypoints;
}

StatusOr<Descriptors> FeatureDatabase::ReadDescriptors(uint32_t image_id) const {
  const std::string where =
      "feature database '" + path_ + "', table descriptors, image_id " + std::to_string(image_id);
  Statement statement;
  int64_t rows = 0, cols = 0;
  CPFLOC_RETURN_IF_ERROR(SelectFeatureRow(db_, where, "descriptors", image_id, &statement, &rows, &cols));
  sqlite3_stmt* row = statement.get();
  if (cols != kDescriptorCols) {
    return InvalidArgumentError(where + ": cols " + std::to_string(cols) + ", expected " +
                                std::to_string(kDescriptorCols) + " (uint8 SIFT descriptors)");
  }
  const size_t expected = static_cast<size_t>(rows) * kDescriptorCols;
  const size_t bytes = static_cast<size_t>(sqlite3_column_bytes(row, 2));
  if (bytes != expected) {
    return InvalidArgumentError(where + ": data blob has " + std::to_string(bytes) +
                                " bytes, expected " + std::to_string(expected) + " (" +
                                std::to_string(rows) + " rows x " +
                                std::to_string(kDescriptorCols) + " uint8)");
  }
  Descriptors descriptors;
  descriptors.num_descriptors = static_cast<uint32_t>(rows);
  CopyBlob(row, 2, expected, &descriptors.data);
  return descriptors;
}

StatusOr<std::vector<uint32_t>> FeatureDatabase::ReadImageIds(const char* table) const {
  const std::string sql = std::string("SELECT image_id FROM ") + table + " ORDER BY image_id";
  Statement statement;
  if (sqlite3_prepare_v2(db_, sql.c_str(), -1, statement.out(), nullptr) != SQLITE_OK) {
    return InternalError("feature database '" + path_ + "': reading table " + table + ": " +
                         SqliteMessage(db_));
  }
  std::vector<uint32_t> ids;
  int rc;
  while ((rc = sqlite3_step(statement.get())) == SQLITE_ROW) {
    const int64_t id = sqlite3_column_int64(statement.get(), 0);
    if (id < 0 || id > std::numeric_limits<uint32_t>::max()) {
      return InvalidArgumentError("feature database '" + path_ + "', table " + table +
                                  ": image_id " + std::to_string(id) + " out of range");
    }
    ids.push_back(static_cast<uint32_t>(id));
  }
  if (rc != SQLITE_DONE) {
    return InternalError("feature database '" + path_ + "': reading table " + table + ": " +
                         SqliteMessage(db_));
  }
  return ids;
}

StatusOr<std::vector<uint32_t>> FeatureDatabase::ReadKeypointImageIds() const {
  return ReadImageIds("keypoints");
}
StatusOr<std::vector<uint32_t>> FeatureDatabase::ReadDescriptorImageIds() const {
  return ReadImageIds("descriptors");
}

Status FeatureDatabase::WriteCamera(const Camera& camera) { return WriteCamera(camera, true); }

Status FeatureDatabase::WriteCamera(const Camera& camera, bool prior_focal_length) {
  CPFLOC_RETURN_IF_ERROR(RequireWritable("WriteCamera"));
  const std::string where = "feature database '" + path_ + "', table cameras, camera_id " +
                            std::to_string(camera.camera_id);
  const int num_params = CameraModelNumParams(camera.model);
  if (num_params < 0 || camera.params.size() != static_cast<size_t>(num_params)) {
    return InvalidArgumentError(where + ": model " + CameraModelName(camera.model) + " needs " +
                                std::to_string(num_params) + " params, the camera has " +
                                std::to_string(camera.params.size()));
  }
  if (camera.width > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()) ||
      camera.height > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
    return InvalidArgumentError(where + ": width or height exceeds SQLite's integer range");
  }
  Statement statement;
  if (sqlite3_prepare_v2(
          db_,
          "INSERT INTO cameras(camera_id, model, width, height, params, prior_focal_length) "
          "VALUES(?, ?, ?, ?, ?, ?)",
          -1, statement.out(), nullptr) != SQLITE_OK) {
    return InternalError(where + ": " + SqliteMessage(db_));
  }
  sqlite3_stmt* s = statement.get();
  sqlite3_bind_int64(s, 1, camera.camera_id);
  sqlite3_bind_int64(s, 2, static_cast<int>(camera.model));
  sqlite3_bind_int64(s, 3, static_cast<int64_t>(camera.width));
  sqlite3_bind_int64(s, 4, static_cast<int64_t>(camera.height));
  sqlite3_bind_blob(s, 5, camera.params.data(),
                    static_cast<int>(camera.params.size() * sizeof(double)), SQLITE_TRANSIENT);
  sqlite3_bind_int(s, 6, prior_focal_length ? 1 : 0);
  if (sqlite3_step(s) != SQLITE_DONE)
    return InvalidArgumentError(where + ": " + SqliteMessage(db_));
  return Status::Ok();
}

Status FeatureDatabase::WriteImage(const DatabaseImage& image) {
  CPFLOC_RETURN_IF_ERROR(RequireWritable("WriteImage"));
  const std::string where =
      "feature database '" + path_ + "', table images, image_id " + std::to_string(image.image_id);
  Statement statement;
  if (sqlite3_prepare_v2(db_, "INSERT INTO images(image_id, name, camera_id) VALUES(?, ?, ?)", -1,
                         statement.out(), nullptr) != SQLITE_OK) {
    return InternalError(where + ": " + SqliteMessage(db_));
  }
  sqlite3_stmt* s = statement.get();
  sqlite3_bind_int64(s, 1, image.image_id);
  sqlite3_bind_text(s, 2, image.name.data(), static_cast<int>(image.name.size()), SQLITE_TRANSIENT);
  sqlite3_bind_int64(s, 3, image.camera_id);
  if (sqlite3_step(s) != SQLITE_DONE) {
    return InvalidArgumentError(where + " ('" + image.name + "'): " + SqliteMessage(db_));
  }
  return Status::Ok();
}

namespace {

Status InsertMatrix(sqlite3* db, const char* table, const std::string& where, uint32_t image_id,
                    uint32_t rows, uint32_t cols, const void* data, size_t bytes) {
  if (bytes > static_cast<size_t>(std::numeric_limits<int>::max())) {
    return InvalidArgumentError(where + ": blob of " + std::to_string(bytes) +
                                " bytes exceeds SQLite's limit");
  }
  const std::string sql =
      std::string("INSERT INTO ") + table + "(image_id, rows, cols, data) VALUES(?, ?, ?, ?)";
  Statement statement;
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, statement.out(), nullptr) != SQLITE_OK) {
    return InternalError(where + ": " + SqliteMessage(db));
  }
  sqlite3_stmt* s = statement.get();
  sqlite3_bind_int64(s, 1, image_id);
  sqlite3_bind_int64(s, 2, rows);
  sqlite3_bind_int64(s, 3, cols);
  if (bytes > 0) {
    sqlite3_bind_blob(s, 4, data, static_cast<int>(bytes), SQLITE_STATIC);
  } else {
    sqlite3_bind_zeroblob(s, 4, 0);
  }
  if (sqlite3_step(s) != SQLITE_DONE) return InvalidArgumentError(where + ": " + SqliteMessage(db));
  return Status::Ok();
}

}  // namespace

Status FeatureDatabase::WriteKeypoints(uint32_t image_id, const Keypoints& keypoints) {
  CPFLOC_RETURN_IF_ERROR(RequireWritable("WriteKeypoints"));
  const std::string where =
      "feature database '" + path_ + "', table keypoints, image_id " + std::to_string(image_id);
  if (keypoints.cols != 2 && keypoints.cols != 4 && keypoints.cols != 6) {
    return InvalidArgumentError(where + ": cols " + std::to_string(keypoints.cols) +
                                " (expected 2, 4 or 6)");
  }
  const size_t expected = static_cast<size_t>(keypoints.num_keypoints) * keypoints.cols;
  if (keypoints.data.size() != expected) {
    return InvalidArgumentError(where + ": data holds " + std::to_string(keypoints.data.size()) +
                                " floats, expected " + std::to_string(expected) + " (" +
                                std::to_string(keypoints.num_keypoints) + " x " +
                                std::to_string(keypoints.cols) + ")");
  }
  return InsertMatrix(db_, "keypoints", where, image_id, keypoints.num_keypoints, keypoints.cols,
                      keypoints.data.data(), expected * sizeof(float));
}

Status FeatureDatabase::WriteDescriptors(uint32_t image_id, const Descriptors& descriptors) {
  CPFLOC_RETURN_IF_ERROR(RequireWritable("WriteDescriptors"));
  const std::string where =
      "feature database '" + path_ + "', table descriptors, image_id " + std::to_string(image_id);
  const size_t expected = static_cast<size_t>(descriptors.num_descriptors) * kDescriptorCols;
  if (descriptors.data.size() != expected) {
    return InvalidArgumentError(where + ": data holds " + std::to_string(descriptors.data.size()) +
                                " bytes, expected " + std::to_string(expected) + " (" +
                                std::to_string(descriptors.num_descriptors) + " x 128)");
  }
  return InsertMatrix(db_, "descriptors", where, image_id, descriptors.num_descriptors,
                      kDescriptorCols, descriptors.data.data(), expected);
}

Status FeatureDatabase::BeginTransaction() {
  CPFLOC_RETURN_IF_ERROR(RequireWritable("BeginTransaction"));
  if (in_transaction_)
    return FailedPreconditionError("feature database '" + path_ +
                                   "': a transaction is already open");
  CPFLOC_RETURN_IF_ERROR(Execute("BEGIN TRANSACTION", "BEGIN"));
  in_transaction_ = true;
  return Status::Ok();
}

Status FeatureDatabase::CommitTransaction() {
  if (!in_transaction_)
    return FailedPreconditionError("feature database '" + path_ +
                                   "': no open transaction to commit");
  CPFLOC_RETURN_IF_ERROR(Execute("COMMIT", "COMMIT"));
  in_transaction_ = false;
  return Status::Ok();
}

Status FeatureDatabase::RollbackTransaction() {
  if (!in_transaction_)
    return FailedPreconditionError("feature database '" + path_ +
                                   "': no open transaction to roll back");
  in_transaction_ = false;
  return Execute("ROLLBACK", "ROLLBACK");
}

}  // namespace cpfloc::colmap
